#include "altimeter_device.h"

#include <math.h>
#include <stdio.h>
#include <string.h>


int sim_altimeter_init(sim_altimeter *a, const auv_config *cfg, uint32_t seed, char *err, size_t errlen)
{
    memset(a, 0, sizeof *a);
    auv_config_reader s;
    auv_config_reader_init(&s, cfg);
    a->period = 1.0 / auv_config_read_real_in(&s, "sim.altimeter_rate", 10, 0.1, 100);
    const double offset[3] = {0, 0, -0.1};
    auv_config_read_vec3(&s, "sim.altimeter_offset", offset, a->offset);
    a->noise_sigma = auv_config_read_real_in(&s, "sim.altimeter_noise", 0.005, 0, 1);
    a->spike = auv_config_read_real_in(&s, "sim.altimeter_spike", 0.01, 0, 1);
    a->no_echo = auv_config_read_real_in(&s, "sim.altimeter_no_echo", 0.005, 0, 1);
    a->max_range = auv_config_read_real_in(&s, "sim.altimeter_max_range", 50, 0.1, 999);
    a->beam_half_angle = auv_config_read_real_in(&s, "sim.altimeter_beam_angle", 0, 0, 60) * M_PI / 360;
    if (auv_config_reader_status(&s, err, errlen)) return -1;
    if (sim_pty_open(&a->pty, "altimeter", err, errlen)) return -1;
    a->noise = sim_noise_new(seed, "altimeter");
    return 0;
}

void sim_altimeter_free(sim_altimeter *a)
{
    sim_pty_close(&a->pty);
    sim_noise_free(a->noise);
    a->noise = NULL;
}

size_t sim_altimeter_format(double range, char *buf, size_t cap)
{
    if (!(range >= 0)) range = 0;
    if (range > 999.999) range = 999.999;
    int n = snprintf(buf, cap, "%07.3fm\r\n", range);
    return n > 0 && (size_t)n < cap ? (size_t)n : 0;
}

double sim_altimeter_first_echo(const auv_pool *pool, const double p[3], double beam_half_angle)
{
    double range = p[2] - auv_pool_floor_z(pool);
    if (!(beam_half_angle > 0)) return range;
    for (int i = 0; i < 2; i++) {
        double lo = p[i] - pool->min_corner[i], hi = pool->min_corner[i] + pool->size[i] - p[i];
        double wall = fmax(0, fmin(lo, hi));
        /* The cone's edge meets the wall at this slant range: shorter than the floor's when
         * the wall stands closer than range sin(half angle). */
        range = fmin(range, wall / sin(beam_half_angle));
    }
    return range;
}

void sim_altimeter_update(sim_altimeter *a, const sim_world *w)
{
    if (w->time + 1e-9 < a->next_time) return;
    a->next_time += a->period;
    if (a->next_time < w->time) a->next_time = w->time + a->period;
    double p[3];
    sim_world_point(w, a->offset, p);
    double range = sim_altimeter_first_echo(&w->pool, p, a->beam_half_angle) + sim_noise_gauss(a->noise, a->noise_sigma);
    if (sim_noise_chance(a->noise, a->spike)) range *= 0.3 + 1.4 * sim_noise_uniform(a->noise);
    if (range > a->max_range || sim_noise_chance(a->noise, a->no_echo)) range = 0;
    char line[32];
    size_t n = sim_altimeter_format(range, line, sizeof line);
    sim_pty_write(&a->pty, line, n);
    a->sent++;
}
