/* The waypoint controller: from the vehicle's state and a request, the wrench
 * (surge, sway, heave force and yaw torque, vehicle frame) that brings the
 * vehicle closer to it. Pure computation: no clock, no messages.
 *
 * Waypoint mode, after the original description ("Propulsion and Navigation"),
 * with d the horizontal distance to the target:
 *   - travel (d > long_distance): the vehicle faces the target and moves with
 *     surge only, its sway velocity damped to zero;
 *   - approach (short_distance < d <= long_distance): it still faces the
 *     target and moves toward it in any direction (surge and sway);
 *   - final (d <= short_distance, held until d exceeds long_distance again so
 *     that a small overshoot does not swing the vehicle round): it turns to
 *     the target heading, and the speed it asks for is proportional to d.
 *   The speed wanted is cruise_speed outside short_distance and
 *   cruise_speed * d / short_distance inside; the horizontal acceleration is
 *   velocity_gain * (speed wanted - velocity). When the heading error exceeds
 *   big_turn the vehicle turns in place first (no translation); a big_turn
 *   above pi, as in the original configuration, never does.
 *   Heading and depth: accelerations kp * error - 2 sqrt(kp) * rate
 *   (critically damped), with kp_heading and kp_depth. Their size against
 *   the horizontal demand sets how the three are weighted when the thrusters
 *   saturate (the whole command is scaled, keeping its direction): a high
 *   kp_depth gives up forward speed to keep depth.
 * Hold mode keeps a depth and heading with zero horizontal velocity; velocity
 * mode follows a vehicle-frame velocity and yaw rate at a held depth; surface
 * mode rises to z = 0 with no horizontal velocity and no turning.
 * Disturbance estimate (a departure from the original controller, for water
 * that moves): with ki_velocity or ki_depth above 0, the controller learns a
 * world-frame acceleration d that it adds to every demand, from the integral of
 * the horizontal velocity's tracking error (ki_velocity, 1/s^2) and of the depth
 * error (ki_depth, 1/s^3), each axis held within max_disturbance (m/s^2, so it
 * cannot wind up past what the thrusters give). A steady current or a
 * buoyancy the model lacks then leaves no standing error in position or depth.
 * It is kept across requests (the water does not change with the waypoint),
 * integrated once per new state (the state's time), and cleared by the idle and
 * surface modes. Both gains 0 (the default): the original law.
 * The accelerations become a wrench through the rigid-body model
 * (lib/dynamics): mass and added mass, inertia, drag at the current velocity,
 * buoyancy and the Coriolis terms.
 */
#ifndef AUV_CONTROL_H
#define AUV_CONTROL_H

#include "dynamics/dynamics.h"

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The same numbering as waypoint_t's MODE_ constants. */
enum {
    AUV_CONTROL_IDLE = 0,
    AUV_CONTROL_WAYPOINT = 1,
    AUV_CONTROL_HOLD = 2,
    AUV_CONTROL_VELOCITY = 3,
    AUV_CONTROL_SURFACE = 4,
};

/* Where in a waypoint approach the controller is. */
enum { AUV_CONTROL_TRAVEL = 0, AUV_CONTROL_APPROACH = 1, AUV_CONTROL_FINAL = 2 };

typedef struct auv_control_params {
    double long_distance;  /* m */
    double short_distance; /* m */
    double big_turn;       /* rad */
    double kp_heading;     /* 1/s^2 */
    double kp_depth;       /* 1/s^2 */
    double cruise_speed;   /* m/s */
    double velocity_gain;  /* 1/s */
    double ki_velocity;    /* 1/s^2: the disturbance estimate from the horizontal velocity error, 0 none */
    double ki_depth;       /* 1/s^3: the disturbance estimate from the depth error, 0 none */
    double max_disturbance; /* m/s^2, each axis of the estimate */
    auv_dynamics_params model;
} auv_control_params;

typedef struct auv_control_target {
    int mode;              /* AUV_CONTROL_ */
    double position[3];    /* world, waypoint mode (z: depth, negative down) */
    double heading;        /* waypoint and hold modes */
    double depth;          /* hold and velocity modes, metres, positive down */
    double velocity[2];    /* velocity mode, vehicle frame, m/s */
    double yaw_rate;       /* velocity mode, rad/s */
} auv_control_target;

typedef struct auv_control_state {
    double position[3]; /* world */
    double velocity[3]; /* world */
    double heading;
    double yaw_rate;
    double time;        /* s, the state's time (for the disturbance estimate's integral) */
} auv_control_state;

typedef struct auv_control_output {
    double wrench[4];        /* what to ask of the thrusters */
    double accel[4];         /* the accelerations it came from, vehicle frame */
    double distance;         /* horizontal distance to the target, m */
    double heading_error;    /* rad, toward the heading wanted now */
    double depth_error;      /* m, positive when the target is deeper */
    int phase;               /* AUV_CONTROL_TRAVEL... in waypoint mode */
    double disturbance[3];   /* the estimate, world frame, m/s^2 */
} auv_control_output;

typedef struct auv_controller {
    auv_control_params params;
    auv_control_target target;
    int phase;
    double disturbance[3]; /* world-frame acceleration the estimate adds, m/s^2 */
    double last_time;      /* the state time the estimate was last integrated at, s; 0 none */
    double want[2];        /* the horizontal velocity the waypoint law asked for, vehicle frame */
} auv_controller;

/* Parameters as in config/vehicle.conf; velocity_gain critically damped. */
void auv_control_defaults(auv_control_params *p);
/* 0, or -1 with the parameter named in err. */
int auv_control_check(const auv_control_params *p, char *err, size_t errlen);

void auv_control_init(auv_controller *c, const auv_control_params *p);
/* A new request: the approach phase starts again. NaN fields count as zero. */
void auv_control_set_target(auv_controller *c, const auv_control_target *t);
/* One computation for a state; never NaN (NaN state fields count as zero). */
void auv_control_update(auv_controller *c, const auv_control_state *s, auv_control_output *out);

struct auv_config;
/* The "propulsion" section's controller keys and the "dynamics" section
 * (docs/config/propulsion.md, docs/config/dynamics.md). */
int auv_control_load(auv_control_params *p, const struct auv_config *cfg, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
