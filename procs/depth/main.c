/* auv-depth: the pressure transducer's voltage (DAC_IN) or the altimeter into
 * the vehicle's depth and filtered depth rate (DEPTH). */
#include <math.h>
#include <string.h>

#include <auv_altitude_t.h>
#include <auv_dac_in_t.h>
#include <auv_depth_t.h>
#include "clock/clock.h"
#include "log/log.h"
#include "nav/nav.h"
#include "proc/proc.h"

#define STALE_TICK_US 100000 /* DEPTH at 10 Hz at least, invalid ones while the input is silent */

typedef struct {
    auv_proc *p;
    int channel;
    double a, b, bottom;
    bool use_altimeter;
    int64_t timeout_us;
    nav_rate rate;
    double depth;         /* the last valid depth, for invalid messages (never NaN) */
    int64_t last_input_utime, last_publish_utime;
    bool warned_channel, warned_disconnected;
    int64_t *c_published, *c_invalid;
} depth_proc;

static void publish(depth_proc *d, int64_t utime, double depth, double volts, bool valid)
{
    auv_depth_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime;
    m.source = d->use_altimeter ? AUV_DEPTH_T_SOURCE_ALTIMETER : AUV_DEPTH_T_SOURCE_PRESSURE;
    m.valid = valid;
    if (valid) {
        d->depth = depth;
        m.depth_rate = nav_rate_update(&d->rate, depth, utime);
        m.volts = volts;
    } else {
        nav_rate_reset(&d->rate); /* a rate across a gap would be made up */
        ++*d->c_invalid;
    }
    m.depth = d->depth;
    auv_depth_t_publish(auv_proc_lcm(d->p), "DEPTH", &m);
    d->last_publish_utime = utime;
    ++*d->c_published;
}

static void on_dac_in(const lcm_recv_buf_t *rbuf, const char *channel, const auv_dac_in_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    depth_proc *d = user;
    int64_t now = auv_clock_now();
    /* A module that does not answer sends no inputs at all: say so, not that the channel is missing. */
    if (msg->connected && (d->channel < 0 || d->channel >= msg->n)) {
        if (!d->warned_channel)
            auv_error("DAC_IN", "depth.channel %d is not among the module's %d inputs", d->channel, msg->n);
        d->warned_channel = true;
        publish(d, now, 0, 0, false);
        return;
    }
    d->warned_channel = false;
    double volts = msg->connected ? msg->volts[d->channel] : (double)NAN;
    if (!msg->connected || !isfinite(volts)) {
        if (!d->warned_disconnected)
            auv_error("DAC_IN", "the DAC module is %s: no depth", msg->connected ? "sending NaN" : "not answering");
        d->warned_disconnected = true;
        publish(d, now, 0, 0, false);
        return;
    }
    if (d->warned_disconnected)
        auv_info("DAC_IN: depth input back");
    d->warned_disconnected = false;
    d->last_input_utime = now;
    publish(d, now, d->b * (volts - d->a), volts, true);
}

static void on_altimeter(const lcm_recv_buf_t *rbuf, const char *channel, const auv_altitude_t *msg,
                         void *user)
{
    (void)rbuf;
    (void)channel;
    depth_proc *d = user;
    int64_t now = auv_clock_now();
    if (msg->status != AUV_ALTITUDE_T_STATUS_OK || !isfinite(msg->altitude)) {
        publish(d, now, 0, 0, false);
        return;
    }
    d->last_input_utime = now;
    publish(d, now, d->bottom - msg->altitude, 0.0, true);
}

static void on_tick(auv_proc *p, void *user)
{
    (void)p;
    depth_proc *d = user;
    int64_t now = auv_clock_now();
    if (now - d->last_input_utime > d->timeout_us && now - d->last_publish_utime >= STALE_TICK_US) {
        if (d->last_input_utime && d->last_publish_utime == d->last_input_utime)
            auv_error(d->use_altimeter ? "ALTIMETER" : "DAC_IN", "no input for %.1f s: depth invalid",
                      (double)d->timeout_us * 1e-6);
        publish(d, now, 0, 0, false);
    }
}

int main(int argc, char **argv)
{
    auv_proc_spec spec = {.name = "depth",
                          .summary = "pressure voltage (DAC_IN) or altimeter into DEPTH with a filtered rate",
                          .needs_config = true};
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p)
        return status;
    static depth_proc d;
    d.p = p;
    d.channel = (int)auv_proc_real(p, "depth.channel", 0);
    d.a = auv_proc_real(p, "depth.a", 0.0);
    d.b = auv_proc_real(p, "depth.b", 1.0);
    d.bottom = auv_proc_real(p, "depth.bottom", 0.0);
    d.use_altimeter = auv_proc_bool(p, "depth.use_altimeter", false);
    d.timeout_us = (int64_t)(auv_proc_real(p, "depth.timeout", 0.5) * 1e6);
    nav_rate_init(&d.rate, auv_proc_real(p, "depth.rate_time_constant", 0.5));
    d.c_published = auv_proc_counter(p, "published");
    d.c_invalid = auv_proc_counter(p, "invalid");
    auv_altitude_t_subscription_t *sub_altitude = NULL;
    auv_dac_in_t_subscription_t *sub_dac = NULL;
    if (d.use_altimeter)
        sub_altitude = auv_altitude_t_subscribe(auv_proc_lcm(p), "ALTIMETER", on_altimeter, &d);
    else
        sub_dac = auv_dac_in_t_subscribe(auv_proc_lcm(p), "DAC_IN", on_dac_in, &d);
    auv_proc_add_timer(p, STALE_TICK_US, on_tick, &d);
    auv_info("depth from %s", d.use_altimeter ? "bottom - altitude" : "b * (volts - a)");
    status = auv_proc_run(p);
    if (sub_altitude)
        auv_altitude_t_unsubscribe(auv_proc_lcm(p), sub_altitude);
    if (sub_dac)
        auv_dac_in_t_unsubscribe(auv_proc_lcm(p), sub_dac);
    auv_proc_free(p);
    return status;
}
