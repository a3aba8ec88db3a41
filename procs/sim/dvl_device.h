/* The simulated DVL: a Workhorse on a pseudo-terminal. It waits for the
 * start-pinging command (CS), then sends a PD0 ensemble every 1/rate seconds
 * of simulated time: bottom track from the true velocity of the point where it
 * is mounted and its height over the floor, in the configured frame, with
 * noise and dropouts (docs/simulator.md). A beam whose footprint falls on a bin's
 * dark interior, or that the hull's pitch or roll tilts past a limit, is weak:
 * it may lose its return (two lost: no bottom lock) or give an outlier. */
#ifndef AUV_SIM_DVL_DEVICE_H
#define AUV_SIM_DVL_DEVICE_H

#include <stdbool.h>
#include <stdint.h>

#include "config/config.h"
#include "noise.h"
#include "pty_device.h"
#include "world.h"

typedef struct {
    sim_pty pty;
    bool pinging;
    char command[64];          /* the line being received */
    size_t command_len;
    double period;             /* s between ensembles */
    double next_time;          /* simulated time of the next ensemble */
    uint32_t ensemble;
    int coord;                 /* PD0_COORD_ */
    int beam_angle_deg;
    /* the true mounting: the dvl section's, or sim.dvl_zero_heading, sim.dvl_angle_to_forward */
    double zero_heading, angle_to_forward, offset[3];
    /* imperfections */
    double velocity_noise;     /* m/s, each velocity component */
    double range_noise;        /* m */
    double heading_noise;      /* rad */
    double dropout;            /* probability of an ensemble without bottom lock */
    double beam_dropout;       /* probability a beam finds no bottom (a 3-beam solution) */
    double min_range, max_range; /* m: bottom lock only between these altitudes */
    double weak_loss;          /* probability a weak beam loses its return */
    double weak_outlier;       /* probability a weak beam (that kept its return) gives an outlier */
    double tilt_limit;         /* rad: a beam tilted further from its own angle than this is weak */
    double no_lock_until;      /* fault injection: no bottom lock before this simulated time */
    sim_noise *noise;
    uint64_t sent, lost_lock, commands, outliers;
    /* FNV-1a of every ensemble's measurements (attitude, bottom track), not of its bytes,
     * which carry the clock time: the same seed gives the same digest. */
    uint64_t digest;
} sim_dvl;

int sim_dvl_init(sim_dvl *d, const auv_config *cfg, uint32_t seed, char *err, size_t errlen);
void sim_dvl_free(sim_dvl *d);
/* Reads what the process sent (commands end with CR or LF). */
void sim_dvl_on_input(sim_dvl *d);
/* Sends the ensembles due by the world's time; utime is the clock time of w->time. */
void sim_dvl_update(sim_dvl *d, const sim_world *w, int64_t utime);

/* The measurement itself, without noise (for tests of the geometry): the
 * bottom's velocity relative to the instrument in frame coord, and the compass
 * heading in degrees, for the world's current state. */
void sim_dvl_measure(const sim_dvl *d, const sim_world *w, int coord, double velocity[3], double *heading_deg);

#endif
