#include "pool/pool.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void auv_pool_defaults(auv_pool *pool)
{
    memset(pool, 0, sizeof *pool);
    pool->min_corner[0] = -5;
    pool->min_corner[1] = -5;
    pool->size[0] = 25;
    pool->size[1] = 15;
    pool->depth = 4.58;
    pool->tile_size = 0.3;
    pool->grout_width = 0.015;
    pool->sound_speed = 1482;
    pool->pinger[0] = 15;
    pool->pinger[1] = 8;
    pool->pinger[2] = -4.0;
    pool->pinger_period = 2.0;
    pool->pinger_frequency = 27000;
}

/* Reads the section in order, each step on the values before it (the bins must
 * lie in the pool just read); stops at the first error. */
int auv_pool_from_config(const auv_config *cfg, auv_pool *pool, char *err, size_t errlen)
{
    auv_config_reader r;
    auv_config_reader_init(&r, cfg);
#define CHECK() \
    do { \
        if (!auv_config_reader_ok(&r)) return auv_config_reader_status(&r, err, errlen); \
    } while (0)
    double v[3];
    double corner[3] = {pool->min_corner[0], pool->min_corner[1], 0};
    auv_config_read_vec3(&r, "pool.min_corner", corner, v);
    pool->min_corner[0] = v[0];
    pool->min_corner[1] = v[1];
    double size[3] = {pool->size[0], pool->size[1], 0};
    auv_config_read_vec3(&r, "pool.size", size, v);
    CHECK();
    if (!(v[0] > 0 && v[1] > 0))
        auv_config_reader_fail(&r, "pool.size", "needs positive x and y, got [%g, %g]", v[0], v[1]);
    CHECK();
    pool->size[0] = v[0];
    pool->size[1] = v[1];
    pool->depth = auv_config_read_positive(&r, "pool.depth", pool->depth);
    pool->tile_size = auv_config_read_positive(&r, "pool.tile_size", pool->tile_size);
    pool->grout_width = auv_config_read_real(&r, "pool.grout_width", pool->grout_width);
    pool->sound_speed = auv_config_read_positive(&r, "pool.sound_speed", pool->sound_speed);
    double length = auv_config_read_positive(&r, "pool.bin_length", 0.91);
    double width = auv_config_read_positive(&r, "pool.bin_width", 0.61);
    double border = auv_config_read_positive(&r, "pool.bin_border", 0.08);
    CHECK();
    if (2 * border >= width)
        auv_config_reader_fail(&r, "pool.bin_border", "leaves no interior in a %g m wide bin", width);
    CHECK();

    double bins[AUV_POOL_MAX_BINS][3];
    size_t n = auv_config_read_vec3s(&r, "pool.bins", bins, AUV_POOL_MAX_BINS, 0);
    CHECK();
    pool->n_bins = n;
    for (size_t i = 0; i < n; i++) {
        auv_pool_bin *b = &pool->bins[i];
        b->center[0] = bins[i][0];
        b->center[1] = bins[i][1];
        b->yaw = bins[i][2];
        b->length = length;
        b->width = width;
        b->border = border;
        if (!auv_pool_over_floor(pool, b->center))
            auv_config_reader_fail(&r, "pool.bins", "bin %zu at [%g, %g] is outside the pool", i, b->center[0],
                                   b->center[1]);
        CHECK();
    }

    auv_config_read_vec3(&r, "pool.pinger", pool->pinger, pool->pinger);
    CHECK();
    if (!auv_pool_over_floor(pool, pool->pinger) || pool->pinger[2] > 0 || pool->pinger[2] < -pool->depth)
        auv_config_reader_fail(&r, "pool.pinger", "at [%g, %g, %g] is outside the water", pool->pinger[0],
                               pool->pinger[1], pool->pinger[2]);
    pool->pinger_period = auv_config_read_positive(&r, "pool.pinger_period", pool->pinger_period);
    pool->pinger_frequency = auv_config_read_positive(&r, "pool.pinger_frequency", pool->pinger_frequency);

    n = auv_config_read_vec3s(&r, "pool.drop_targets", pool->targets, AUV_POOL_MAX_TARGETS, 0);
    CHECK();
#undef CHECK
    if (n == 0 && !auv_config_has(cfg, "pool.drop_targets")) {
        for (size_t i = 0; i < pool->n_bins; i++) {
            pool->targets[i][0] = pool->bins[i].center[0];
            pool->targets[i][1] = pool->bins[i].center[1];
            pool->targets[i][2] = auv_pool_floor_z(pool);
        }
        n = pool->n_bins;
    }
    pool->n_targets = n;
    return 0;
}

double auv_pool_floor_z(const auv_pool *pool) { return -pool->depth; }

bool auv_pool_over_floor(const auv_pool *pool, const double p[2])
{
    return p[0] >= pool->min_corner[0] && p[0] <= pool->min_corner[0] + pool->size[0] &&
           p[1] >= pool->min_corner[1] && p[1] <= pool->min_corner[1] + pool->size[1];
}

/* Index of the first bin whose rectangle (or its interior, inside the border) contains p. */
static int bin_within(const auv_pool *pool, const double p[2], bool interior)
{
    for (size_t i = 0; i < pool->n_bins; i++) {
        const auv_pool_bin *b = &pool->bins[i];
        double inset = interior ? b->border : 0;
        double dx = p[0] - b->center[0], dy = p[1] - b->center[1];
        double c = cos(b->yaw), s = sin(b->yaw);
        double along = c * dx + s * dy, across = -s * dx + c * dy;
        if (fabs(along) <= b->length / 2 - inset && fabs(across) <= b->width / 2 - inset) return (int)i;
    }
    return -1;
}

int auv_pool_bin_at(const auv_pool *pool, const double p[2]) { return bin_within(pool, p, false); }

int auv_pool_bin_interior_at(const auv_pool *pool, const double p[2])
{
    return bin_within(pool, p, true);
}

int auv_pool_nearest_target(const auv_pool *pool, const double p[2], double *distance)
{
    int best = -1;
    double best_d = INFINITY;
    for (size_t i = 0; i < pool->n_targets; i++) {
        double d = hypot(p[0] - pool->targets[i][0], p[1] - pool->targets[i][1]);
        if (d < best_d) {
            best_d = d;
            best = (int)i;
        }
    }
    if (distance) *distance = best_d;
    return best;
}
