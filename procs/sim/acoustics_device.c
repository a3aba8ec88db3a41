#include "acoustics_device.h"

#include <math.h>
#include <stdio.h>
#include <string.h>


/* The array as it truly is: sim.hydrophones when set (the same number of them), so that a
 * run shows what a vehicle with a mismeasured array records (script/auv-calibrate
 * hydrophones must recover it, docs/calibration.md), else acoustics.hydrophones. */
static size_t read_true_array(auv_config_reader *s, const auv_config *cfg, sim_acoustics *a)
{
    size_t n = auv_config_read_vec3s(s, "acoustics.hydrophones", a->position, ACOUSTICS_MAX_HYDROPHONES, 0);
    if (!auv_config_has(cfg, "acoustics.hydrophones")) {
        /* No array configured: a 0.15 m square one under the vehicle's centre. */
        static const double square[4][3] = {{0.075, 0.075, -0.2}, {-0.075, 0.075, -0.2},
                                            {-0.075, -0.075, -0.2}, {0.075, -0.075, -0.2}};
        memcpy(a->position, square, sizeof square);
        n = 4;
    }
    if (n < 2 && auv_config_reader_ok(s))
        auv_config_reader_fail(s, "acoustics.hydrophones", "has %zu hydrophones, expected 2 to %d", n,
                               ACOUSTICS_MAX_HYDROPHONES);
    if (auv_config_has(cfg, "sim.hydrophones")) auv_config_read_vec3s(s, "sim.hydrophones", a->position, n, n);
    return n;
}

int sim_acoustics_init(sim_acoustics *a, const auv_config *cfg, const auv_pool *pool, uint32_t seed, char *err,
                       size_t errlen)
{
    memset(a, 0, sizeof *a);
    auv_config_reader s;
    auv_config_reader_init(&s, cfg);
    a->n = (int)read_true_array(&s, cfg, a);
    a->speed_of_sound = auv_config_read_real_in(&s, "acoustics.speed_of_sound", pool->sound_speed, 1000, 2000);
    a->timing_noise = auv_config_read_real_in(&s, "sim.acoustics_noise", 1e-6, 0, 1e-2);
    a->dropout = auv_config_read_real_in(&s, "sim.acoustics_dropout", 0.02, 0, 1);
    a->max_range = auv_config_read_real_in(&s, "sim.acoustics_max_range", 100, 0.1, 10000);
    a->next_ping = auv_config_read_real_in(&s, "sim.pinger_phase", 0.5, 0, 3600);
    a->multipath = auv_config_read_real_in(&s, "sim.acoustics_multipath", 0, 0, 1);
    a->jitter = auv_config_read_real_in(&s, "sim.pinger_jitter", 0, 0, 1);

    if (auv_config_reader_status(&s, err, errlen)) return -1;
    if (sim_pty_open(&a->pty, "acoustics", err, errlen)) return -1;
    a->noise = sim_noise_new(seed, "acoustics");
    return 0;
}

void sim_acoustics_free(sim_acoustics *a)
{
    sim_pty_close(&a->pty);
    sim_noise_free(a->noise);
    a->noise = NULL;
}

void sim_acoustics_image(const auv_pool *pool, int r, double image[3])
{
    memcpy(image, pool->pinger, 3 * sizeof *image);
    const double west = pool->min_corner[0], south = pool->min_corner[1];
    switch (r) {
    case SIM_REFLECTOR_SURFACE: image[2] = -image[2]; break;
    case SIM_REFLECTOR_WEST: image[0] = 2 * west - image[0]; break;
    case SIM_REFLECTOR_EAST: image[0] = 2 * (west + pool->size[0]) - image[0]; break;
    case SIM_REFLECTOR_SOUTH: image[1] = 2 * south - image[1]; break;
    case SIM_REFLECTOR_NORTH: image[1] = 2 * (south + pool->size[1]) - image[1]; break;
    }
}

/* Arrival time at each hydrophone of a ping from `source` (the pinger, or its image for a
 * reflected path): straight-line distance over the speed of sound. */
static void arrivals(const sim_acoustics *a, const sim_world *w, const double source[3], double *t)
{
    for (int i = 0; i < a->n; i++) {
        double h[3];
        sim_world_point(w, a->position[i], h);
        t[i] = sqrt((h[0] - source[0]) * (h[0] - source[0]) + (h[1] - source[1]) * (h[1] - source[1]) +
                    (h[2] - source[2]) * (h[2] - source[2])) /
               a->speed_of_sound;
    }
}

/* Which reflection a multipath ping took: each plane as likely as its echo is loud, which
 * falls as 1 / path length (spherical spreading). */
static int pick_reflector(sim_acoustics *a, const sim_world *w)
{
    double weight[SIM_REFLECTORS], total = 0;
    for (int r = 0; r < SIM_REFLECTORS; r++) {
        double image[3];
        sim_acoustics_image(&w->pool, r, image);
        const double *c = w->body.position;
        weight[r] = 1 / fmax(0.1, sqrt((c[0] - image[0]) * (c[0] - image[0]) + (c[1] - image[1]) * (c[1] - image[1]) +
                                       (c[2] - image[2]) * (c[2] - image[2])));
        total += weight[r];
    }
    double u = sim_noise_uniform(a->noise) * total;
    for (int r = 0; r < SIM_REFLECTORS - 1; r++) {
        if (u < weight[r]) return r;
        u -= weight[r];
    }
    return SIM_REFLECTORS - 1;
}

static void fill_packet(const sim_acoustics *a, const double *t, const sim_world *w, acoustics_packet *p)
{
    memset(p, 0, sizeof *p);
    p->sequence = a->sequence;
    p->frequency_hz = w->pool.pinger_frequency;
    int k = 0;
    for (int i = 0; i < a->n; i++)
        for (int j = i + 1; j < a->n; j++) {
            p->a[k] = (uint8_t)i;
            p->b[k] = (uint8_t)j;
            p->tdoa_s[k] = t[j] - t[i];
            k++;
        }
    p->n_pairs = k;
}

void sim_acoustics_packet(const sim_acoustics *a, const sim_world *w, acoustics_packet *p)
{
    double t[ACOUSTICS_MAX_HYDROPHONES];
    arrivals(a, w, w->pool.pinger, t);
    fill_packet(a, t, w, p);
}

void sim_acoustics_update(sim_acoustics *a, const sim_world *w)
{
    if (w->time + 1e-9 < a->next_ping) return;
    /* A pinger's period wanders a little; it never runs backwards or doubles up. */
    a->next_ping += fmax(0.5 * w->pool.pinger_period, w->pool.pinger_period + sim_noise_gauss(a->noise, a->jitter));
    if (a->next_ping < w->time) a->next_ping = w->time + w->pool.pinger_period;
    const double *c = w->body.position, *q = w->pool.pinger;
    double range = sqrt((c[0] - q[0]) * (c[0] - q[0]) + (c[1] - q[1]) * (c[1] - q[1]) + (c[2] - q[2]) * (c[2] - q[2]));
    a->sequence++;
    if (range > a->max_range || sim_noise_chance(a->noise, a->dropout)) return;
    double source[3], t[ACOUSTICS_MAX_HYDROPHONES];
    if (sim_noise_chance(a->noise, a->multipath))
        sim_acoustics_image(&w->pool, pick_reflector(a, w), source);
    else
        memcpy(source, w->pool.pinger, sizeof source);
    arrivals(a, w, source, t);
    for (int i = 0; i < a->n; i++) t[i] += sim_noise_gauss(a->noise, a->timing_noise);
    acoustics_packet p;
    fill_packet(a, t, w, &p);
    uint8_t buf[ACOUSTICS_MAX_PACKET];
    size_t n = acoustics_encode(&p, buf, sizeof buf);
    if (n) {
        sim_pty_write(&a->pty, buf, n);
        a->sent++;
    }
}
