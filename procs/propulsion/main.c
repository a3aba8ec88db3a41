/* auv-propulsion: WAYPOINT and STATE in, THRUST out. The controller
 * (lib/control), the allocation and voltage model (lib/thruster) and the
 * failsafes (guard.h); recomputed on every STATE and on a timer.
 * Configuration: docs/config/propulsion.md. */
#include "clock/clock.h"
#include "control/control.h"
#include "log/log.h"
#include "proc/proc.h"
#include "thruster/thruster.h"

#include "guard.h"

#include <auv_arming_t.h>
#include <auv_dac_in_t.h>
#include <auv_heartbeat_t.h>
#include <auv_thrust_t.h>
#include <auv_vehicle_state_t.h>
#include <auv_waypoint_t.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

typedef struct prop_ctx {
    auv_proc *proc;
    auv_thrusters thr;
    auv_controller ctl;
    guard guard;
    bool no_dac;
    double nominal_supply;     /* volts the thrust model was measured at */
    double supply;             /* the last measured, 0 none */
    auv_vehicle_state_t state; /* the last one */
    char last_reason[200];     /* the last reason logged */
    guard_cause last_cause;
    int8_t mode;
    int32_t sequence;
    int64_t *computes, *zeroed, *requests;
} prop_ctx;

static void publish(prop_ctx *c, const auv_thrust_cmd *cmd, int8_t mode, const char *reason)
{
    int16_t channel[AUV_THRUSTER_MAX];
    int8_t saturated[AUV_THRUSTER_MAX];
    double force[AUV_THRUSTER_MAX], volts[AUV_THRUSTER_MAX];
    for (size_t i = 0; i < c->thr.n; i++) {
        channel[i] = (int16_t)c->thr.channel[i];
        saturated[i] = cmd->saturated[i];
        force[i] = cmd->force[i];
        volts[i] = cmd->volts[i];
    }
    auv_thrust_t msg = {
        .utime = auv_clock_now(),
        .state_utime = c->guard.have_state ? c->state.utime : 0,
        .n = (int32_t)c->thr.n,
        .force = force,
        .voltage = volts,
        .channel = channel,
        .saturated = saturated,
        .scale = cmd->scale,
        .mode = mode,
        .reason = (char *)reason,
    };
    memcpy(msg.wrench, cmd->wrench, sizeof msg.wrench);
    auv_thrust_t_publish(auv_proc_lcm(c->proc), "THRUST", &msg);
}

/* Logs a reason once, when its cause changes (the text carries ages that change at every
 * computation). */
static void note_reason(prop_ctx *c, const char *reason, bool failsafe)
{
    guard_cause cause = c->guard.cause;
    if (cause == c->last_cause)
        return;
    if (failsafe)
        auv_warn("failsafe", "thrusters to zero: %s", reason);
    else if (reason[0])
        auv_log_event("propulsion: %s", reason);
    else
        auv_log_event("propulsion: following the request again (was: %s)", c->last_reason);
    c->last_cause = cause;
    snprintf(c->last_reason, sizeof c->last_reason, "%s", reason);
}

/* One computation from the last state: the failsafes first, then the law. */
static void compute(prop_ctx *c)
{
    (*c->computes)++;
    auv_thrust_cmd cmd;
    char why[200] = "";
    int mode = c->ctl.target.mode;
    bool need_source = mode != AUV_CONTROL_IDLE;
    guard_verdict v = guard_check(&c->guard, auv_clock_now(), need_source, why, sizeof why);
    if (v == GUARD_ZERO) {
        (*c->zeroed)++;
        /* Waiting at start, and the arming state's own decisions (disarmed, killed), are not faults. */
        guard_cause k = c->guard.cause;
        note_reason(c, why, k != GUARD_AWAIT_STATE && k != GUARD_AWAIT_ARMING && k != GUARD_NOT_ARMED);
        auv_thrusters_zero(&c->thr, &cmd);
        publish(c, &cmd, (int8_t)mode, why);
        return;
    }
    auv_controller *ctl = &c->ctl;
    auv_control_target saved = ctl->target;
    if (v == GUARD_SURFACE && mode != AUV_CONTROL_SURFACE) {
        auv_control_target up = {.mode = AUV_CONTROL_SURFACE};
        ctl->target = up;
        mode = AUV_CONTROL_SURFACE;
    }
    note_reason(c, why, false);
    auv_control_state s;
    memcpy(s.position, c->state.position, sizeof s.position);
    memcpy(s.velocity, c->state.velocity, sizeof s.velocity);
    s.heading = c->state.heading;
    s.yaw_rate = c->state.angular_velocity;
    s.time = (double)c->state.utime * 1e-6;
    auv_control_output out;
    auv_control_update(ctl, &s, &out);
    if (v == GUARD_SURFACE)
        ctl->target = saved; /* the request is kept for when the latch clears */
    auv_thrusters_command(&c->thr, out.wrench, &cmd);
    publish(c, &cmd, (int8_t)mode, mode == AUV_CONTROL_IDLE ? "idle" : why);
}

static void on_state(const lcm_recv_buf_t *rbuf, const char *channel, const auv_vehicle_state_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    prop_ctx *c = user;
    c->state = *msg;
    bool finite = isfinite(msg->depth) && isfinite(msg->heading) && isfinite(msg->angular_velocity);
    for (int i = 0; i < 3; i++)
        finite = finite && isfinite(msg->position[i]) && isfinite(msg->velocity[i]);
    guard_state(&c->guard, msg->utime, auv_clock_now(), msg->depth,
                msg->position_valid && msg->heading_valid && msg->depth_valid && finite);
    compute(c);
}

/* A request that only repeats the one in force keeps the approach's phase. */
static bool same_request(const auv_control_target *a, const auv_control_target *b)
{
    return a->mode == b->mode && !memcmp(a->position, b->position, sizeof a->position) &&
           a->heading == b->heading && a->depth == b->depth && !memcmp(a->velocity, b->velocity, sizeof a->velocity) &&
           a->yaw_rate == b->yaw_rate;
}

static void on_waypoint(const lcm_recv_buf_t *rbuf, const char *channel, const auv_waypoint_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    prop_ctx *c = user;
    (*c->requests)++;
    auv_control_target t = {
        .mode = msg->mode,
        .heading = msg->heading,
        .depth = msg->depth,
        .yaw_rate = msg->yaw_rate,
    };
    memcpy(t.position, msg->position, sizeof t.position);
    t.velocity[0] = msg->velocity[0];
    t.velocity[1] = msg->velocity[1];
    if (msg->mode < AUV_WAYPOINT_T_MODE_IDLE || msg->mode > AUV_WAYPOINT_T_MODE_SURFACE)
        auv_error("WAYPOINT", "request %d from \"%s\": mode %d is unknown; idling", msg->sequence, msg->source,
                  msg->mode);
    if (!same_request(&t, &c->ctl.target) || msg->sequence != c->sequence) {
        auv_control_set_target(&c->ctl, &t);
        auv_log_event("propulsion: request %d from \"%s\": mode %d, position [%g, %g, %g], heading %g, depth %g",
                      msg->sequence, msg->source, c->ctl.target.mode, t.position[0], t.position[1], t.position[2],
                      t.heading, t.depth);
    }
    c->sequence = msg->sequence;
    guard_request(&c->guard, msg->source, auv_clock_now());
    if (c->guard.have_state)
        compute(c);
}

static void on_heartbeat(const lcm_recv_buf_t *rbuf, const char *channel, const auv_heartbeat_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    prop_ctx *c = user;
    guard_heartbeat(&c->guard, msg->name, msg->state, auv_clock_now());
}

static void on_arming(const lcm_recv_buf_t *rbuf, const char *channel, const auv_arming_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    prop_ctx *c = user;
    int before = c->guard.arming_state;
    guard_arming(&c->guard, msg->state, auv_clock_now());
    if (msg->state != before)
        compute(c); /* a kill or an abort acts now, not at the next tick */
}

static void on_dac_in(const lcm_recv_buf_t *rbuf, const char *channel, const auv_dac_in_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    prop_ctx *c = user;
    c->supply = msg->connected ? msg->supply_voltage : 0;
}

/* A sagging supply gives less thrust per volt (thrust goes with the square of
 * the motor's speed, the speed with the supply): lower the limits and ask for
 * more voltage, up to the model's range. */
static void on_check_supply(auv_proc *p, void *user)
{
    (void)p;
    prop_ctx *c = user;
    if (c->no_dac || !(c->supply > 0) || !(c->nominal_supply > 0))
        return;
    double r = pow(c->supply / c->nominal_supply, 2);
    r = fmin(1.0, fmax(0.25, r));
    if (fabs(r - c->thr.thrust_ratio) > 0.02) {
        auv_logf(r < 0.8 ? AUV_LOG_WARN : AUV_LOG_INFO, "supply",
                 "supply %.2f V against %.2f V nominal: thrust limits at %.0f%%", c->supply, c->nominal_supply,
                 100 * r);
        c->thr.thrust_ratio = r;
    }
}

static void on_tick(auv_proc *p, void *user)
{
    (void)p;
    compute(user);
}

static int configure(prop_ctx *c, auv_proc *p)
{
    const auv_config *cfg = auv_proc_config(p);
    char err[500];
    auv_control_params params;
    if (auv_thrusters_load(&c->thr, cfg, err, sizeof err) || auv_control_load(&params, cfg, err, sizeof err)) {
        auv_error("config", "%s", err);
        return -1;
    }
    auv_control_init(&c->ctl, &params);
    double rate = auv_proc_real(p, "propulsion.rate", 25);
    double state_timeout = auv_proc_real(p, "propulsion.state_timeout", 0.5);
    double hb_timeout = auv_proc_real(p, "propulsion.heartbeat_timeout", 1.5);
    double max_depth = auv_proc_real(p, "propulsion.max_depth", 10);
    double first_state_timeout = auv_proc_real(p, "propulsion.first_state_timeout", 10);
    double check_period = auv_proc_real(p, "propulsion.check_supply_period", 1000000);
    c->nominal_supply = auv_proc_real(p, "propulsion.supply_voltage", 33);
    c->no_dac = auv_proc_bool(p, "propulsion.no_dac", false);
    if (!(rate >= 20 && rate <= 1000) || !(state_timeout > 0) || !(hb_timeout > 0) || !(max_depth > 0) ||
        !(first_state_timeout > 0) || !(check_period >= 1000)) {
        auv_error("config", "propulsion: rate must be 20..1000 Hz, state_timeout, heartbeat_timeout, "
                            "max_depth and first_state_timeout positive, check_supply_period at least 1000 us");
        return -1;
    }
    guard_init(&c->guard, (int64_t)(state_timeout * 1e6), (int64_t)(hb_timeout * 1e6), max_depth);
    guard_expect_state(&c->guard, auv_clock_now(), (int64_t)(first_state_timeout * 1e6));
    /* With the arming process on (docs/config/safety.md), nothing drives unless it says running. */
    bool require_arming = auv_proc_bool(p, "devices.arming", false);
    double arming_timeout = auv_proc_real(p, "propulsion.arming_timeout", 0.5);
    if (!(arming_timeout > 0)) {
        auv_error("config", "propulsion.arming_timeout must be positive");
        return -1;
    }
    if (require_arming)
        guard_require_arming(&c->guard, (int64_t)(arming_timeout * 1e6));
    c->computes = auv_proc_counter(p, "computes");
    c->zeroed = auv_proc_counter(p, "zeroed");
    c->requests = auv_proc_counter(p, "requests");
    if (auv_proc_add_timer(p, (int64_t)(1e6 / rate), on_tick, c) < 0 ||
        auv_proc_add_timer(p, (int64_t)check_period, on_check_supply, c) < 0)
        return -1;
    auv_info("%zu thrusters, recomputing at %g Hz and on every state; state timeout %g s, heartbeat timeout "
             "%g s, max depth %g m; %s",
             c->thr.n, rate, state_timeout, hb_timeout, max_depth,
             require_arming ? "driving only while the arming state is running" : "no arming state required");
    return 0;
}

int main(int argc, char **argv)
{
    auv_proc_spec spec = {.name = "propulsion", .summary = "waypoint controller: WAYPOINT and STATE in, THRUST out"};
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p)
        return status;
    static prop_ctx c;
    c.proc = p;
    if (configure(&c, p)) {
        auv_proc_free(p);
        return 78;
    }
    lcm_t *lcm = auv_proc_lcm(p);
    auv_vehicle_state_t_subscription_t *s_state = auv_vehicle_state_t_subscribe(lcm, "STATE", on_state, &c);
    auv_waypoint_t_subscription_t *s_wp = auv_waypoint_t_subscribe(lcm, "WAYPOINT", on_waypoint, &c);
    auv_heartbeat_t_subscription_t *s_hb = auv_heartbeat_t_subscribe(lcm, "HEARTBEAT", on_heartbeat, &c);
    auv_dac_in_t_subscription_t *s_in = auv_dac_in_t_subscribe(lcm, "DAC_IN", on_dac_in, &c);
    auv_arming_t_subscription_t *s_arm = auv_arming_t_subscribe(lcm, "ARMING", on_arming, &c);
    status = auv_proc_run(p);
    auv_arming_t_unsubscribe(lcm, s_arm);
    auv_vehicle_state_t_unsubscribe(lcm, s_state);
    auv_waypoint_t_unsubscribe(lcm, s_wp);
    auv_heartbeat_t_unsubscribe(lcm, s_hb);
    auv_dac_in_t_unsubscribe(lcm, s_in);
    /* The last word on THRUST is zero, so the dac process need not wait for its stale timeout. */
    auv_thrust_cmd zero;
    auv_thrusters_zero(&c.thr, &zero);
    publish(&c, &zero, AUV_CONTROL_IDLE, "propulsion stopped");
    auv_proc_free(p);
    return status;
}
