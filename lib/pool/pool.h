/* The pool: the world the vehicle swims in, as the configuration's `pool`
 * section describes it (docs/config/sim.md).
 *
 * World frame: x east, y north, z up, the surface at z = 0, the floor a flat
 * plane at z = -depth. Headings and bin orientations are radians,
 * counter-clockwise from +x. The simulator moves the vehicle in it, renders the
 * cameras' view of it and scores dropped markers against it; tests read it to
 * know where things are.
 */
#ifndef AUV_POOL_H
#define AUV_POOL_H

#include <stdbool.h>
#include <stddef.h>

#include "config/config.h"

#ifdef __cplusplus
extern "C" {
#endif

enum { AUV_POOL_MAX_BINS = 16, AUV_POOL_MAX_TARGETS = 16 };

/* A bin lying on the floor: a black rectangle inside a white border. */
typedef struct {
    double center[2];   /* world x, y */
    double yaw;         /* direction of the long side, radians from +x */
    double length;      /* long side, metres, border included */
    double width;       /* short side */
    double border;      /* white border width */
} auv_pool_bin;

typedef struct {
    double min_corner[2];   /* world x, y of the floor's south-west corner */
    double size[2];         /* extent along x and y, metres */
    double depth;           /* floor depth below the surface, metres (positive) */
    double tile_size;       /* floor tile side, metres */
    double grout_width;     /* dark line between tiles, metres */
    double sound_speed;     /* m/s */
    size_t n_bins;
    auv_pool_bin bins[AUV_POOL_MAX_BINS];
    double pinger[3];       /* world position of the acoustic pinger */
    double pinger_period;   /* seconds between pings */
    double pinger_frequency;/* Hz */
    size_t n_targets;       /* marker drop targets: the bins' centres unless configured */
    double targets[AUV_POOL_MAX_TARGETS][3];
} auv_pool;

/* The example pool: 25 m by 15 m, 4.58 m deep, no bins, a pinger at a corner. */
void auv_pool_defaults(auv_pool *pool);

/* Reads the `pool` section over the defaults. Returns 0, or -1 with a message
 * naming the key (and where it was defined) in err: a mistyped key, a
 * non-positive size, too many bins, a bin or the pinger outside the pool. */
int auv_pool_from_config(const auv_config *cfg, auv_pool *pool, char *err, size_t errlen);

/* z of the floor (negative). */
double auv_pool_floor_z(const auv_pool *pool);
/* The point's x, y lie over the floor. */
bool auv_pool_over_floor(const auv_pool *pool, const double p[2]);
/* Index of the bin whose rectangle contains the world point x, y, or -1. */
int auv_pool_bin_at(const auv_pool *pool, const double p[2]);
/* Index of the bin whose dark interior (inside the white border) contains x, y, or -1. */
int auv_pool_bin_interior_at(const auv_pool *pool, const double p[2]);
/* Index of the drop target nearest to x, y (-1 when none) and its distance. */
int auv_pool_nearest_target(const auv_pool *pool, const double p[2], double *distance);

#ifdef __cplusplus
}
#endif
#endif
