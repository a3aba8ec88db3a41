#include "nav/nav.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define DEG (M_PI / 180.0)

double nav_wrap(double a)
{
    a = fmod(a, 2.0 * M_PI);
    if (a <= -M_PI)
        a += 2.0 * M_PI;
    else if (a > M_PI)
        a -= 2.0 * M_PI;
    return a;
}

void nav_rate_init(nav_rate *r, double time_constant_s)
{
    memset(r, 0, sizeof *r);
    r->time_constant_s = time_constant_s > 0.0 ? time_constant_s : 0.0;
}

void nav_rate_reset(nav_rate *r)
{
    nav_rate_init(r, r->time_constant_s);
}

static double rate_step(nav_rate *r, double delta, double value, int64_t utime)
{
    if (!r->have_value || utime <= r->last_utime) {
        r->have_value = true;
        r->last_value = value;
        r->last_utime = utime;
        return r->rate;
    }
    /* Samples closer than this to the last one taken are left for the next: over a few
     * microseconds (two read in one batch) the difference is the timing's noise, not
     * the motion. */
    if (utime - r->last_utime < NAV_RATE_MIN_SPAN_US)
        return r->rate;
    double dt = (double)(utime - r->last_utime) * 1e-6;
    double raw = delta / dt;
    if (!r->have_rate) {
        r->rate = raw; /* the first difference: no start-up transient from 0 */
        r->have_rate = true;
    } else {
        r->rate += (raw - r->rate) * dt / (r->time_constant_s + dt);
    }
    r->last_value = value;
    r->last_utime = utime;
    return r->rate;
}

double nav_rate_update(nav_rate *r, double value, int64_t utime)
{
    return rate_step(r, value - r->last_value, value, utime);
}

double nav_rate_update_angle(nav_rate *r, double angle, int64_t utime)
{
    return rate_step(r, nav_wrap(angle - r->last_value), angle, utime);
}

void nav_init(nav_state *n, const nav_config *cfg)
{
    memset(n, 0, sizeof *n);
    n->cfg = *cfg;
    n->position[0] = cfg->start_pos[0];
    n->position[1] = cfg->start_pos[1];
    nav_rate_init(&n->yaw, cfg->rate_time_constant_s);
}

double nav_heading(const nav_config *cfg, double compass_deg)
{
    return nav_wrap(cfg->zero_heading - cfg->angle_to_forward - compass_deg * DEG);
}

bool nav_update(nav_state *n, const nav_sample *sample)
{
    const nav_config *c = &n->cfg;
    int64_t utime = sample->utime;
    if (sample->heading_valid) {
        n->heading = nav_heading(c, sample->heading_deg);
        n->heading_valid = true;
        n->yaw_rate = nav_rate_update_angle(&n->yaw, n->heading, utime);
    } else {
        n->heading_valid = false;
    }
    /* With a lever arm the velocity needs the yaw rate, which takes two headings:
     * until then it would be off by w x r, so it is not given. */
    const double *arm = c->offset_from_center;
    bool rate_known = n->yaw.have_rate || (arm[0] == 0.0 && arm[1] == 0.0);
    bool lock = n->heading_valid && rate_known && sample->velocity_valid;
    if (lock) {
        const double *v = sample->velocity;
        memcpy(n->velocity_dvl, v, sizeof n->velocity_dvl);
        /* The DVL's frame into the vehicle's: turned by the mounting angle. */
        double ca = cos(c->angle_to_forward), sa = sin(c->angle_to_forward);
        double vv[3] = {ca * v[0] - sa * v[1], sa * v[0] + ca * v[1], v[2]};
        /* The DVL sits at r from the centre: its velocity is the centre's plus w x r. */
        const double *r = c->offset_from_center;
        vv[0] -= -n->yaw_rate * r[1];
        vv[1] -= n->yaw_rate * r[0];
        memcpy(n->velocity_vehicle, vv, sizeof vv);
        double ch = cos(n->heading), sh = sin(n->heading);
        double w[2] = {ch * vv[0] - sh * vv[1], sh * vv[0] + ch * vv[1]};
        /* Trapezoid from the last locked sample: across lost ensembles and samples
         * without lock too, as long as that is no more than max_gap ago (a dropout of
         * an ensemble or two must not lose the distance covered meanwhile). */
        int64_t since = utime - n->last_lock_utime;
        if (n->have_lock_velocity && since > 0 && since <= c->max_gap_us) {
            double dt = (double)since * 1e-6;
            n->position[0] += 0.5 * (n->lock_velocity_world[0] + w[0]) * dt;
            n->position[1] += 0.5 * (n->lock_velocity_world[1] + w[1]) * dt;
        }
        n->velocity_world[0] = n->lock_velocity_world[0] = w[0];
        n->velocity_world[1] = n->lock_velocity_world[1] = w[1];
        n->have_lock_velocity = true;
        n->last_lock_utime = utime;
        n->position_valid = true;
    } else {
        n->velocity_world[0] = n->velocity_world[1] = 0.0;
        memset(n->velocity_vehicle, 0, sizeof n->velocity_vehicle);
    }
    n->velocity_valid = lock;
    n->utime = utime;
    n->have_sample = true;
    nav_age(n, utime);
    return lock;
}

void nav_age(nav_state *n, int64_t now)
{
    if (n->velocity_valid && now - n->utime > n->cfg.max_gap_us)
        n->velocity_valid = false;
    if (n->position_valid && (double)(now - n->last_lock_utime) * 1e-6 > n->cfg.lock_timeout_s)
        n->position_valid = false;
}
