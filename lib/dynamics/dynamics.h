/* A rigid-body model of the vehicle in surge, sway, heave and yaw.
 *
 * Frames: world x east, y north, z up with the surface at z = 0; vehicle x
 * forward, y left, z up. Roll and pitch are taken as zero (the vehicle is
 * passively stable in both), so the vehicle's z is the world's z.
 *
 * With body velocities nu = (u, v, w, r) and the wrench tau = (X, Y, Z, N):
 *   m_u du/dt = X + m_v v r - (l_u + q_u |u|) u
 *   m_v dv/dt = Y - m_u u r - (l_v + q_v |v|) v
 *   m_w dw/dt = Z + b(z)    - (l_w + q_w |w|) w
 *   I_r dr/dt = N - (m_v - m_u) u v - (l_r + q_r |r|) r
 * where m_u = mass + added_mass[0] (and so on), I_r = inertia + added_inertia,
 * b(z) the net buoyancy: `buoyancy` newtons upward when submerged (weight
 * included); above the surface the displaced volume shrinks linearly over the
 * hull's height `surface_band`, to the whole weight pulling down when out of
 * the water (so a vehicle with dead thrusters comes up and floats there).
 * Integrated with fourth-order Runge-Kutta at a fixed step.
 *
 * Current: the water may move (the state's `current`, world frame). Drag acts on
 * the velocity through the water, nu - (the current in the vehicle frame); the
 * Coriolis terms stay on the velocity over ground (a slowly varying current, the
 * usual simplification). nu, the position and what a DVL measures stay over
 * ground, so a current shows as a drift the controller has to fight.
 *
 * The propulsion controller uses the same parameters for its inverse model
 * (accelerations to force and torque); the simulator integrates them.
 */
#ifndef AUV_DYNAMICS_H
#define AUV_DYNAMICS_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct auv_dynamics_params {
    double mass;            /* kg, in air */
    double added_mass[3];   /* kg, surge, sway, heave */
    double inertia;         /* kg m^2 about the vertical axis */
    double added_inertia;   /* kg m^2 */
    double linear_drag[4];  /* N/(m/s) for u, v, w; N m/(rad/s) for r */
    double quadratic_drag[4]; /* N/(m/s)^2 and N m/(rad/s)^2 */
    double buoyancy;        /* N, net upward force when submerged (weight included) */
    double surface_band;    /* m, the hull's height: buoyancy fades over it at the surface */
    double step;            /* s, the integration step */
} auv_dynamics_params;

typedef struct auv_body_state {
    double position[3]; /* world, m */
    double heading;     /* rad, counter-clockwise from +x, wrapped to (-pi, pi] */
    double nu[4];       /* body frame u, v, w (m/s) and yaw rate r (rad/s), over ground */
    double current[3];  /* world-frame velocity of the water, m/s (0: still water) */
} auv_body_state;

/* Sensible values for the vehicle of config/vehicle.conf (30 kg). */
void auv_dynamics_defaults(auv_dynamics_params *p);

/* Checks the parameters: 0, or -1 with the problem named in err. */
int auv_dynamics_check(const auv_dynamics_params *p, char *err, size_t errlen);

/* Body-frame accelerations (du, dv, dw, dr) for a state and a wrench. */
void auv_dynamics_accel(const auv_dynamics_params *p, const auv_body_state *s, const double wrench[4],
                        double accel[4]);
/* The wrench that gives accelerations `accel` at the state's velocities
 * (the inverse of auv_dynamics_accel): what the controller asks for. */
void auv_dynamics_wrench_for(const auv_dynamics_params *p, const auv_body_state *s, const double accel[4],
                             double wrench[4]);

/* One integration step of length h with the wrench held constant. */
void auv_dynamics_step(const auv_dynamics_params *p, auv_body_state *s, const double wrench[4], double h);
/* Advances by `seconds` in whole steps of p->step (a last, shorter step for
 * the remainder), the wrench held constant. */
void auv_dynamics_advance(const auv_dynamics_params *p, auv_body_state *s, const double wrench[4], double seconds);

/* World-frame velocity of a state (x, y, z). */
void auv_dynamics_world_velocity(const auv_body_state *s, double v[3]);

/* Wraps an angle to (-pi, pi]. */
double auv_dynamics_wrap_angle(double a);

struct auv_config;
/* Reads the "dynamics" section (keys in docs/config/dynamics.md), every key
 * defaulting to auv_dynamics_defaults. 0, or -1 with the key named in err. */
int auv_dynamics_load(auv_dynamics_params *p, const struct auv_config *cfg, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
