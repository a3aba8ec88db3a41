/* Dead reckoning from a DVL: heading bias and mounting angle, the lever arm
 * with the rotation correction, integration into position; and the filtered
 * rate every sensor process uses (depth rate, yaw rate, altitude rate).
 * Nav knows no DVL protocol: the process turns its instrument's records into
 * nav_samples (procs/dvl: PD0 ensembles, by lib/pd0).
 *
 * Frames: the DVL frame is the instrument's own (x along its forward axis,
 * beam 3 for an RDI; y left; z up); the vehicle frame is x forward, y left,
 * z up; the world frame is x, y horizontal, z up, headings counter-clockwise
 * from world +x. The DVL's compass heading h (clockwise, of the DVL's forward
 * axis) gives the vehicle's world heading
 *     heading = zero_heading - angle_to_forward - h,
 * where angle_to_forward is the DVL's forward axis measured counter-clockwise
 * from the vehicle's. docs/config/dvl.md has the details and an example.
 * Pure functions over caller-owned state; no I/O, no globals.
 */
#ifndef AUV_NAV_H
#define AUV_NAV_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A first-order filtered derivative over irregular sample times. */
typedef struct {
    double time_constant_s; /* 0: the raw difference */
    double rate;
    double last_value;
    int64_t last_utime;
    bool have_value, have_rate;
} nav_rate;

void nav_rate_init(nav_rate *r, double time_constant_s);
/* Adds a sample and returns the filtered rate (0 until two samples have come).
 * A sample at or before the previous one's time only replaces the value; one less
 * than NAV_RATE_MIN_SPAN_US after it is not taken (the next difference spans it). */
#define NAV_RATE_MIN_SPAN_US 20000
double nav_rate_update(nav_rate *r, double value, int64_t utime);
/* The same for an angle in radians: differences are wrapped to (-pi, pi]. */
double nav_rate_update_angle(nav_rate *r, double angle, int64_t utime);
void nav_rate_reset(nav_rate *r);

/* Wraps an angle to (-pi, pi]. */
double nav_wrap(double angle);

typedef struct {
    double zero_heading;          /* radians */
    double angle_to_forward;      /* radians, the DVL's forward axis from the vehicle's, counter-clockwise */
    double offset_from_center[3]; /* the DVL's position in the vehicle frame, metres */
    double start_pos[3];          /* world, metres (z is not used: depth gives it) */
    double lock_timeout_s;        /* position stays valid this long without bottom lock */
    double rate_time_constant_s;  /* of the yaw-rate filter */
    int64_t max_gap_us;           /* no integration across a longer gap between samples */
} nav_config;

typedef struct {
    nav_config cfg;
    double position[2];         /* world x, y */
    double velocity_world[2];
    double velocity_vehicle[3]; /* of the vehicle's centre */
    double velocity_dvl[3];     /* the DVL's own velocity over ground, DVL frame */
    double heading;             /* world, wrapped */
    double yaw_rate;            /* rad/s, counter-clockwise positive */
    bool heading_valid;
    bool velocity_valid;        /* the last sample had bottom lock */
    bool position_valid;        /* bottom lock within lock_timeout */
    int64_t utime, last_lock_utime;
    bool have_sample;
    double lock_velocity_world[2]; /* at the last locked sample: integration bridges from it */
    bool have_lock_velocity;
    nav_rate yaw;
} nav_state;

void nav_init(nav_state *n, const nav_config *cfg);

/* The vehicle's world heading from the DVL's compass heading (degrees). */
double nav_heading(const nav_config *cfg, double compass_deg);

/* One sample of a DVL, whatever its protocol: what dead reckoning needs. */
typedef struct {
    int64_t utime;       /* when it was measured, on the sample's own clock */
    bool heading_valid;  /* the instrument's compass gave a heading */
    double heading_deg;  /* that compass heading (degrees, clockwise) of the DVL's forward axis */
    bool velocity_valid; /* bottom lock: velocity holds a solution */
    double velocity[3];  /* the DVL's velocity over ground in the DVL frame, m/s */
} nav_sample;

/* One sample: updates heading, yaw rate, the velocities and (with bottom lock)
 * the position. Returns n->velocity_valid. With a lever arm, the first sample
 * gives no velocity: the yaw rate needs two. */
bool nav_update(nav_state *n, const nav_sample *s);

/* Time passing without samples: clears velocity_valid and position_valid when due. */
void nav_age(nav_state *n, int64_t now_utime);

#ifdef __cplusplus
}
#endif
#endif
