#include "noise.h"

#include <glib.h>
#include <math.h>
#include <stdlib.h>

struct sim_noise {
    GRand *rand;
    bool has_spare;
    double spare;
};

sim_noise *sim_noise_new(uint32_t seed, const char *stream)
{
    sim_noise *n = calloc(1, sizeof *n);
    if (!n) return NULL;
    guint32 mixed = seed ^ (guint32)g_str_hash(stream);
    n->rand = g_rand_new_with_seed(mixed);
    return n;
}

void sim_noise_free(sim_noise *n)
{
    if (!n) return;
    g_rand_free(n->rand);
    free(n);
}

double sim_noise_uniform(sim_noise *n) { return g_rand_double(n->rand); }

bool sim_noise_chance(sim_noise *n, double p) { return p > 0 && g_rand_double(n->rand) < p; }

double sim_noise_gauss(sim_noise *n, double sigma)
{
    if (!(sigma > 0)) return 0;
    if (n->has_spare) {
        n->has_spare = false;
        return sigma * n->spare;
    }
    /* Box-Muller: two uniforms give two independent normals. */
    double u1 = 1.0 - g_rand_double(n->rand); /* (0, 1], so log is finite */
    double u2 = g_rand_double(n->rand);
    double r = sqrt(-2.0 * log(u1));
    n->spare = r * sin(2 * M_PI * u2);
    n->has_spare = true;
    return sigma * r * cos(2 * M_PI * u2);
}

void sim_noise_markov_step(sim_noise *n, double *x, int count, double sigma, double tau, double h)
{
    double a = exp(-h / tau), b = sigma * sqrt(1 - a * a);
    for (int i = 0; i < count; i++) x[i] = x[i] * a + (b > 0 ? sim_noise_gauss(n, b) : 0);
}
