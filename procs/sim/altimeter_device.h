/* The simulated altimeter: a Tritech PA500 streaming its ASCII range lines
 * (`xxx.xxxm` CR LF, metres) on a pseudo-terminal, from the height of its
 * mounting point over the floor, with noise, occasional spikes and no-echo
 * readings (docs/simulator.md). With a beam width (sim.altimeter_beam_angle), a
 * wall within the beam's cone answers first: a shorter range. */
#ifndef AUV_SIM_ALTIMETER_DEVICE_H
#define AUV_SIM_ALTIMETER_DEVICE_H

#include <stddef.h>
#include <stdint.h>

#include "config/config.h"
#include "noise.h"
#include "pty_device.h"
#include "world.h"

typedef struct {
    sim_pty pty;
    double period, next_time;
    double offset[3];        /* mounting point, vehicle frame */
    double noise_sigma;      /* m */
    double spike;            /* probability of a wild reading */
    double no_echo;          /* probability of no echo (the PA500 then reports 0) */
    double max_range;        /* m: beyond, no echo */
    double beam_half_angle;  /* rad, half the cone's width; 0: a thin beam that sees only the floor */
    sim_noise *noise;
    uint64_t sent;
} sim_altimeter;

int sim_altimeter_init(sim_altimeter *a, const auv_config *cfg, uint32_t seed, char *err, size_t errlen);
void sim_altimeter_free(sim_altimeter *a);
void sim_altimeter_update(sim_altimeter *a, const sim_world *w);
/* The range the transducer at world point p, looking straight down, hears first: the floor,
 * or a wall the cone reaches before it (its nearest point in the cone, at the cone's edge). */
double sim_altimeter_first_echo(const auv_pool *pool, const double p[3], double beam_half_angle);
/* The PA500 line for a range in metres (clamped to 0..999.999): "012.345m\r\n". */
size_t sim_altimeter_format(double range, char *buf, size_t cap);

#endif
