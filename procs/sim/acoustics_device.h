/* The simulated hydrophone board on a pseudo-terminal: at every ping of the
 * pool's pinger, the packet of pairwise arrival-time differences
 * (docs/protocols/acoustics.md, written with lib/acoustics's encoder) for the
 * configured array at the vehicle's true pose, with timing noise. A ping may
 * arrive by a reflection instead (sim.acoustics_multipath): the board then
 * times the path from the pinger's image in the surface or a wall, as if the
 * image were the pinger. The pinger's period may wander (sim.pinger_jitter). */
#ifndef AUV_SIM_ACOUSTICS_DEVICE_H
#define AUV_SIM_ACOUSTICS_DEVICE_H

#include <stdint.h>

#include "acoustics/acoustics.h"
#include "config/config.h"
#include "noise.h"
#include "pty_device.h"
#include "world.h"

/* The planes a ping can bounce off on its way, in sim_acoustics_image's order. */
enum { SIM_REFLECTOR_SURFACE, SIM_REFLECTOR_WEST, SIM_REFLECTOR_EAST, SIM_REFLECTOR_SOUTH, SIM_REFLECTOR_NORTH,
       SIM_REFLECTORS };

typedef struct {
    sim_pty pty;
    int n;                                         /* hydrophones */
    double position[ACOUSTICS_MAX_HYDROPHONES][3]; /* vehicle frame */
    double speed_of_sound;
    double next_ping;          /* simulated time of the next ping */
    double timing_noise;       /* s, per arrival */
    double dropout;            /* probability a ping is not heard */
    double max_range;          /* m: farther pings are not heard */
    double multipath;          /* probability a ping arrives by a surface or wall reflection */
    double jitter;             /* s, standard deviation of each period */
    uint16_t sequence;
    sim_noise *noise;
    uint64_t sent;
} sim_acoustics;

int sim_acoustics_init(sim_acoustics *a, const auv_config *cfg, const auv_pool *pool, uint32_t seed, char *err,
                       size_t errlen);
void sim_acoustics_free(sim_acoustics *a);
void sim_acoustics_update(sim_acoustics *a, const sim_world *w);
/* The noiseless packet for the world's current pose, by the direct path. */
void sim_acoustics_packet(const sim_acoustics *a, const sim_world *w, acoustics_packet *p);
/* The pinger's image in reflector r (the pinger mirrored in that plane of the pool). */
void sim_acoustics_image(const auv_pool *pool, int r, double image[3]);

#endif
