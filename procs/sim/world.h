/* The simulated world: the pool, the vehicle's rigid body driven by the
 * thrusters, and the markers it drops. Advanced in fixed steps; the devices
 * read it to make their output. */
#ifndef AUV_SIM_WORLD_H
#define AUV_SIM_WORLD_H

#include <stdbool.h>
#include <stddef.h>

#include "dynamics/dynamics.h"
#include "noise.h"
#include "pool/pool.h"
#include "thruster/thruster.h"

enum { SIM_MAX_MARKERS = 8 };

typedef struct {
    double position[3];
    double velocity[3];
    bool landed;
    int bin;            /* index of the bin it landed in, -1 none */
    double drop_time;   /* simulated seconds */
    double land_time;
} sim_marker;

typedef struct {
    auv_pool pool;
    auv_dynamics_params dynamics;
    auv_thrusters thrusters;
    auv_body_state body;
    double time;                          /* simulated seconds since start */
    double force[AUV_THRUSTER_MAX];       /* N per thruster as applied */
    double force_asked[AUV_THRUSTER_MAX]; /* N per thruster the outputs ask for */
    double wrench[4];

    /* the water: a mean current and a first-order Gauss-Markov gust about it (world frame) */
    double current_mean[3];               /* m/s, sim.current */
    double current_gust;                  /* m/s, the gust's standard deviation */
    double current_tau;                   /* s, its time constant */
    double gust[3];                       /* the gust now */
    sim_noise *current_noise;
    /* the hull's pitch and roll (rad, bow up and starboard down positive): a Gauss-Markov
     * rocking the level dynamics do not have, for the devices that see attitude */
    double sway[2];
    double sway_sigma, sway_tau;          /* rad, s */
    sim_noise *sway_noise;
    /* the thrusters: first-order spin-up and a dead band */
    double thruster_tau;                  /* s, 0: at once */
    double thruster_dead_band;            /* N: asked for less than this, a thruster does not turn */

    /* markers */
    int markers_loaded;                   /* left in the dropper */
    double dropper_offset[3];             /* release point, vehicle frame */
    double marker_sink_speed;             /* terminal sinking speed, m/s */
    double marker_drag_time;              /* s for a marker to lose the vehicle's velocity */
    size_t n_markers;
    sim_marker markers[SIM_MAX_MARKERS];
} sim_world;

/* Reads the pool, dynamics, propulsion (thruster geometry and model) and
 * sim sections; the vehicle starts at sim.start_position with sim.start_heading.
 * 0, or -1 with the reason in err. */
int sim_world_load(sim_world *w, const auv_config *cfg, uint32_t seed, char *err, size_t errlen);
void sim_world_free(sim_world *w);

/* Thrust of every thruster from the DAC's analog outputs (volts by channel). */
void sim_world_set_outputs(sim_world *w, const double *volts_by_channel, size_t n_channels);
/* Thrusters stop (the DAC lost power or the simulator was told so). */
void sim_world_thrusters_dead(sim_world *w);

/* One fixed step: the water, the thrusters' spin, the body and the falling markers. */
void sim_world_step(sim_world *w);

/* Releases a marker at the dropper; false when none is left. */
bool sim_world_drop(sim_world *w);

/* World velocity of the vehicle, and of a point fixed to it (lever arm in the vehicle frame). */
void sim_world_velocity(const sim_world *w, double v[3]);
void sim_world_point_velocity(const sim_world *w, const double lever[3], double v[3]);
/* A vehicle-frame point in world coordinates. */
void sim_world_point(const sim_world *w, const double lever[3], double p[3]);
/* Height of a vehicle-frame point over the floor. */
double sim_world_altitude(const sim_world *w, const double lever[3]);

#endif
