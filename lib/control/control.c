/* The waypoint controller: the law is described in control.h. */
#include "control/control.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static double finite_or_zero(double x) { return isfinite(x) ? x : 0.0; }

void auv_control_defaults(auv_control_params *p)
{
    memset(p, 0, sizeof *p);
    p->long_distance = 1.5;
    p->short_distance = 0.5;
    p->big_turn = 3.149;
    p->kp_heading = 1;
    p->kp_depth = 4;
    p->cruise_speed = 0.5;
    /* Final approach x'' = g (c/s) e - g x' is critically damped at g = 4 c / s. */
    p->velocity_gain = 4 * p->cruise_speed / p->short_distance;
    p->max_disturbance = 0.5;
    auv_dynamics_defaults(&p->model);
}

int auv_control_check(const auv_control_params *p, char *err, size_t errlen)
{
    struct {
        const char *name;
        double value;
    } positive[] = {
        {"short_distance", p->short_distance}, {"long_distance", p->long_distance}, {"big_turn", p->big_turn},
        {"kp_heading", p->kp_heading},         {"kp_depth", p->kp_depth},           {"cruise_speed", p->cruise_speed},
        {"velocity_gain", p->velocity_gain},
    };
    for (size_t i = 0; i < sizeof positive / sizeof positive[0]; i++) {
        if (!(positive[i].value > 0) || !isfinite(positive[i].value)) {
            snprintf(err, errlen, "%s is %g: it must be a positive number", positive[i].name, positive[i].value);
            return -1;
        }
    }
    if (!(p->ki_velocity >= 0) || !(p->ki_depth >= 0) || !(p->max_disturbance >= 0) || !isfinite(p->ki_velocity) ||
        !isfinite(p->ki_depth) || !isfinite(p->max_disturbance)) {
        snprintf(err, errlen, "ki_velocity (%g), ki_depth (%g) and max_disturbance (%g) must be 0 or more",
                 p->ki_velocity, p->ki_depth, p->max_disturbance);
        return -1;
    }
    if (p->long_distance < p->short_distance) {
        snprintf(err, errlen, "long_distance (%g m) is shorter than short_distance (%g m)", p->long_distance,
                 p->short_distance);
        return -1;
    }
    return auv_dynamics_check(&p->model, err, errlen);
}

void auv_control_init(auv_controller *c, const auv_control_params *p)
{
    memset(c, 0, sizeof *c);
    c->params = *p;
    c->target.mode = AUV_CONTROL_IDLE;
    c->phase = AUV_CONTROL_TRAVEL;
}

void auv_control_set_target(auv_controller *c, const auv_control_target *t)
{
    auv_control_target s = *t;
    for (int i = 0; i < 3; i++)
        s.position[i] = finite_or_zero(s.position[i]);
    s.heading = finite_or_zero(s.heading);
    s.depth = finite_or_zero(s.depth);
    s.velocity[0] = finite_or_zero(s.velocity[0]);
    s.velocity[1] = finite_or_zero(s.velocity[1]);
    s.yaw_rate = finite_or_zero(s.yaw_rate);
    if (s.mode < AUV_CONTROL_IDLE || s.mode > AUV_CONTROL_SURFACE)
        s.mode = AUV_CONTROL_IDLE;
    c->target = s;
    c->phase = AUV_CONTROL_TRAVEL;
}

/* Critically damped second-order demand. */
static double pd(double kp, double error, double rate) { return kp * error - 2 * sqrt(kp) * rate; }

/* Body-frame horizontal acceleration toward a body-frame velocity. */
static void track_velocity(const auv_control_params *p, const double want[2], const double nu[4], double accel[4])
{
    accel[0] = p->velocity_gain * (want[0] - nu[0]);
    accel[1] = p->velocity_gain * (want[1] - nu[1]);
}

static void waypoint(auv_controller *c, const auv_control_state *s, const double nu[4], auv_control_output *out)
{
    const auv_control_params *p = &c->params;
    const auv_control_target *t = &c->target;
    double ex = t->position[0] - s->position[0], ey = t->position[1] - s->position[1];
    double d = hypot(ex, ey);
    out->distance = d;

    if (d <= p->short_distance)
        c->phase = AUV_CONTROL_FINAL;
    else if (d > p->long_distance)
        c->phase = AUV_CONTROL_TRAVEL;
    else if (c->phase != AUV_CONTROL_FINAL)
        c->phase = AUV_CONTROL_APPROACH;
    out->phase = c->phase;

    double heading_wanted = c->phase == AUV_CONTROL_FINAL || d < 1e-9 ? t->heading : atan2(ey, ex);
    double eh = auv_dynamics_wrap_angle(heading_wanted - s->heading);
    out->heading_error = eh;

    double speed = p->cruise_speed * (d < p->short_distance ? d / p->short_distance : 1.0);
    double want[2] = {0, 0};
    if (fabs(eh) <= p->big_turn && d > 1e-9) {
        if (c->phase == AUV_CONTROL_TRAVEL) {
            /* Surge only; a heading still off by more than 90 degrees asks for none. */
            want[0] = speed * fmax(0.0, cos(eh));
        } else {
            double ch = cos(s->heading), sh = sin(s->heading);
            double vx = speed * ex / d, vy = speed * ey / d;
            want[0] = ch * vx + sh * vy;
            want[1] = -sh * vx + ch * vy;
        }
    }
    track_velocity(p, want, nu, out->accel);
    c->want[0] = want[0];
    c->want[1] = want[1];
    out->accel[3] = pd(p->kp_heading, eh, nu[3]);
    out->depth_error = -(t->position[2] - s->position[2]);
    out->accel[2] = pd(p->kp_depth, t->position[2] - s->position[2], nu[2]);
}

/* Integrates the estimate over the time since the last new state, then adds it to the
 * demand (turned into the vehicle frame). */
static void estimate_disturbance(auv_controller *c, const auv_control_state *s, const auv_body_state *body,
                                 const double want_body[2], auv_control_output *out)
{
    const auv_control_params *p = &c->params;
    double dt = c->last_time > 0 ? s->time - c->last_time : 0;
    if (s->time > 0 && (dt > 0 || c->last_time <= 0)) c->last_time = s->time;
    if (dt > 0 && dt < 1.0) { /* a longer gap (a restart, a stall) integrates nothing */
        double ch = cos(s->heading), sh = sin(s->heading);
        double eu = want_body[0] - body->nu[0], ev = want_body[1] - body->nu[1];
        double err[3] = {ch * eu - sh * ev, sh * eu + ch * ev, -out->depth_error};
        double k[3] = {p->ki_velocity, p->ki_velocity, p->ki_depth};
        for (int i = 0; i < 3; i++)
            c->disturbance[i] = fmax(-p->max_disturbance, fmin(p->max_disturbance,
                                                               c->disturbance[i] + k[i] * err[i] * dt));
    }
    double ch = cos(s->heading), sh = sin(s->heading);
    const double *d = c->disturbance;
    out->accel[0] += ch * d[0] + sh * d[1];
    out->accel[1] += -sh * d[0] + ch * d[1];
    out->accel[2] += d[2];
    memcpy(out->disturbance, d, sizeof out->disturbance);
}

void auv_control_update(auv_controller *c, const auv_control_state *in, auv_control_output *out)
{
    const auv_control_params *p = &c->params;
    const auv_control_target *t = &c->target;
    memset(out, 0, sizeof *out);
    out->phase = c->phase;

    auv_control_state s;
    for (int i = 0; i < 3; i++) {
        s.position[i] = finite_or_zero(in->position[i]);
        s.velocity[i] = finite_or_zero(in->velocity[i]);
    }
    s.heading = auv_dynamics_wrap_angle(in->heading);
    s.yaw_rate = finite_or_zero(in->yaw_rate);
    s.time = finite_or_zero(in->time);

    /* The body-frame state the model needs. */
    auv_body_state body;
    memset(&body, 0, sizeof body);
    double ch = cos(s.heading), sh = sin(s.heading);
    memcpy(body.position, s.position, sizeof body.position);
    body.heading = s.heading;
    body.nu[0] = ch * s.velocity[0] + sh * s.velocity[1];
    body.nu[1] = -sh * s.velocity[0] + ch * s.velocity[1];
    body.nu[2] = s.velocity[2];
    body.nu[3] = s.yaw_rate;

    const double stop[2] = {0, 0};
    double want_body[2] = {0, 0}; /* the horizontal velocity asked for, for the estimate */
    switch (t->mode) {
    case AUV_CONTROL_WAYPOINT:
        waypoint(c, &s, body.nu, out);
        break;
    case AUV_CONTROL_HOLD:
        track_velocity(p, stop, body.nu, out->accel);
        out->heading_error = auv_dynamics_wrap_angle(t->heading - s.heading);
        out->accel[3] = pd(p->kp_heading, out->heading_error, body.nu[3]);
        out->depth_error = t->depth + s.position[2];
        out->accel[2] = pd(p->kp_depth, -t->depth - s.position[2], body.nu[2]);
        break;
    case AUV_CONTROL_VELOCITY:
        track_velocity(p, t->velocity, body.nu, out->accel);
        want_body[0] = t->velocity[0];
        want_body[1] = t->velocity[1];
        out->accel[3] = 2 * sqrt(p->kp_heading) * (t->yaw_rate - body.nu[3]);
        out->depth_error = t->depth + s.position[2];
        out->accel[2] = pd(p->kp_depth, -t->depth - s.position[2], body.nu[2]);
        break;
    case AUV_CONTROL_SURFACE:
        track_velocity(p, stop, body.nu, out->accel);
        out->accel[3] = -2 * sqrt(p->kp_heading) * body.nu[3];
        out->depth_error = s.position[2];
        out->accel[2] = pd(p->kp_depth, -s.position[2], body.nu[2]);
        memset(c->disturbance, 0, sizeof c->disturbance);
        c->last_time = 0;
        break;
    default: /* idle: no thrust at all */
        memset(c->disturbance, 0, sizeof c->disturbance);
        c->last_time = 0;
        return;
    }
    if (t->mode != AUV_CONTROL_SURFACE)
        estimate_disturbance(c, &s, &body, t->mode == AUV_CONTROL_WAYPOINT ? c->want : want_body, out);
    auv_dynamics_wrench_for(&p->model, &body, out->accel, out->wrench);
    for (int i = 0; i < 4; i++)
        out->wrench[i] = finite_or_zero(out->wrench[i]);
}
