/* Seeded noise: one generator per device, each seeded from the run's seed and
 * the device's name, so a run is reproducible and adding a device does not
 * change the noise another device sees. glib's GRand (Mersenne Twister). */
#ifndef AUV_SIM_NOISE_H
#define AUV_SIM_NOISE_H

#include <stdbool.h>
#include <stdint.h>

typedef struct sim_noise sim_noise;

sim_noise *sim_noise_new(uint32_t seed, const char *stream);
void sim_noise_free(sim_noise *n);
/* Normal with mean 0 and standard deviation sigma (0 when sigma <= 0). */
double sim_noise_gauss(sim_noise *n, double sigma);
/* Uniform in [0, 1). */
double sim_noise_uniform(sim_noise *n);
/* true with probability p. */
bool sim_noise_chance(sim_noise *n, double p);
/* One step of h seconds of n first-order Gauss-Markov processes x (spread sigma, time
 * constant tau), exact for the step: x' = x e^(-h/tau) + sigma sqrt(1 - e^(-2h/tau)) w,
 * so the spread stays sigma. No draw when sigma is 0. */
void sim_noise_markov_step(sim_noise *n, double *x, int count, double sigma, double tau, double h);

#endif
