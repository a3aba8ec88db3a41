/* auv-arming: the vehicle's one arming state. DAC_IN (the kill switch, mission
 * switch, leak sensor and battery, decoded by lib/safety), the operator's abort
 * (COMMAND) and the mission's end (BEHAVIOR_EVENT) in; ARMING out, at every
 * transition and ten times a second. Every transition goes to events.log.
 * States and their rules: docs/running.md, "Arming"; keys: docs/config/safety.md. */
#include "clock/clock.h"
#include "command/command.h"
#include "dac/dac.h"
#include "log/log.h"
#include "proc/proc.h"
#include "safety/safety.h"

#include <auv_arming_t.h>
#include <auv_behavior_event_t.h>
#include <auv_command_t.h>
#include <auv_dac_in_t.h>
#include <auv_heartbeat_t.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PUBLISH_PERIOD_US 100000

typedef struct arming_ctx {
    auv_proc *proc;
    auv_arming arming;
    auv_command_verifier *commands;
    int64_t last_input;        /* clock time of the last DAC_IN, 0 none */
    bool inputs_lost;          /* said so once */
    int64_t *transitions, *stale_inputs;
} arming_ctx;

static void publish(arming_ctx *c)
{
    const auv_arming *a = &c->arming;
    auv_arming_t msg = {
        .utime = auv_clock_now(),
        .state = (int8_t)a->state,
        .reason = (char *)a->reason,
        .since = a->since,
        .kill = a->inputs.known && a->inputs.kill_pulled,
        .mission_switch = a->inputs.known && a->inputs.mission_on,
        .leak = a->inputs.known && a->inputs.leak,
        .battery_voltage = a->inputs.known ? a->inputs.battery_voltage : (double)NAN,
    };
    auv_arming_t_publish(auv_proc_lcm(c->proc), "ARMING", &msg);
    int8_t hb = a->state == AUV_ARMING_ABORTED || a->state == AUV_ARMING_KILLED ? AUV_HEARTBEAT_T_STATE_DEGRADED
                                                                                : AUV_HEARTBEAT_T_STATE_OK;
    auv_proc_set_state(c->proc, hb, auv_arming_state_name(a->state));
}

/* What a call of the machine did: each transition logged and published, the note logged. */
static void report(arming_ctx *c, int from, int did)
{
    auv_arming *a = &c->arming;
    if (did & AUV_ARMING_NOTE)
        auv_log_event("arming: %s", a->note);
    if (did & AUV_ARMING_CHANGED) {
        (*c->transitions)++;
        auv_log_event("arming: %s -> %s: %s", auv_arming_state_name(from), auv_arming_state_name(a->state),
                      a->reason);
        publish(c);
    }
}

/* The inputs as they stand: each transition they make, one at a time (arming, then the
 * countdown, then running, may follow from one reading). */
static void update(arming_ctx *c, const auv_safety_inputs *in)
{
    for (int i = 0; i < 8; i++) {
        int from = c->arming.state;
        int did = auv_arming_update(&c->arming, in, auv_clock_now());
        report(c, from, did);
        if (!(did & AUV_ARMING_CHANGED))
            break;
    }
}

static void on_dac_in(const lcm_recv_buf_t *rbuf, const char *channel, const auv_dac_in_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    arming_ctx *c = user;
    auv_safety_inputs in;
    auv_safety_decode(&c->arming.cfg, msg, &in);
    if (in.known) {
        c->last_input = auv_clock_now();
        if (c->inputs_lost)
            auv_log_event("arming: the DAC module's inputs are read again");
        c->inputs_lost = false;
    }
    update(c, &in);
}

static void on_command(const lcm_recv_buf_t *rbuf, const char *channel, const auv_command_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    arming_ctx *c = user;
    if (!msg->name || strcmp(msg->name, "abort"))
        return; /* the others are not the arming state's */
    if (!auv_command_accept(c->commands, msg))
        return;
    char why[96];
    snprintf(why, sizeof why, "aborted by the operator (counter %lld)", (long long)msg->counter);
    int from = c->arming.state;
    int did = auv_arming_abort(&c->arming, why, auv_clock_now());
    if (!did)
        auv_log_event("arming: operator abort (counter %lld) while %s: nothing to abort", (long long)msg->counter,
                      auv_arming_state_name(from));
    report(c, from, did);
}

static void on_behavior_event(const lcm_recv_buf_t *rbuf, const char *channel, const auv_behavior_event_t *msg,
                              void *user)
{
    (void)rbuf;
    (void)channel;
    arming_ctx *c = user;
    if (!msg->kind || strcmp(msg->kind, "mission_end"))
        return;
    int from = c->arming.state;
    report(c, from, auv_arming_mission_ended(&c->arming, msg->status, msg->text, auv_clock_now()));
}

static void on_tick(auv_proc *p, void *user)
{
    (void)p;
    arming_ctx *c = user;
    int64_t now = auv_clock_now();
    if (now - c->last_input > (int64_t)(c->arming.cfg.input_timeout * 1e6)) {
        /* No reading: the state holds (safety.h); said once, counted always. */
        (*c->stale_inputs)++;
        if (!c->inputs_lost && c->last_input)
            auv_log_event("arming: no reading of the safety inputs for %.2f s: the state holds, nothing arms",
                     (double)(now - c->last_input) / 1e6);
        c->inputs_lost = c->last_input != 0;
        auv_safety_inputs none = {.known = false, .battery_voltage = NAN};
        update(c, &none);
    } else {
        update(c, &c->arming.inputs); /* the countdown runs on the clock, not on the readings */
    }
    publish(c);
}

int main(int argc, char **argv)
{
    auv_proc_spec spec = {.name = "arming",
                          .summary = "the arming state: DAC_IN, COMMAND and BEHAVIOR_EVENT in, ARMING out"};
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p)
        return status;
    static arming_ctx c;
    c.proc = p;
    char err[400];
    auv_dac_map map;
    auv_safety_config cfg;
    if (auv_dac_map_load(&map, auv_proc_config(p), err, sizeof err) ||
        auv_safety_load(&cfg, auv_proc_config(p), map.n_discrete, map.n_inputs, err, sizeof err)) {
        auv_error("config", "%s", err);
        auv_proc_free(p);
        return 78;
    }
    auv_arming_init(&c.arming, &cfg, auv_clock_now());
    c.transitions = auv_proc_counter(p, "transitions");
    c.stale_inputs = auv_proc_counter(p, "stale_inputs");
    c.commands = auv_command_verifier_for(p);
    lcm_t *lcm = auv_proc_lcm(p);
    auv_dac_in_t_subscription_t *s_in = auv_dac_in_t_subscribe(lcm, "DAC_IN", on_dac_in, &c);
    auv_command_t_subscription_t *s_cmd = auv_command_t_subscribe(lcm, "COMMAND", on_command, &c);
    auv_behavior_event_t_subscription_t *s_ev = auv_behavior_event_t_subscribe(lcm, "BEHAVIOR_EVENT",
                                                                               on_behavior_event, &c);
    if (auv_proc_add_timer(p, PUBLISH_PERIOD_US, on_tick, &c) < 0) {
        auv_proc_free(p);
        return 70;
    }
    auv_info("kill DI%d (pulled at %d), mission DI%d (on at %d), leak DI%d (wet at %d), battery AI%d x %g "
             "(warn %g V, surface %g V), countdown %g s, restart on re-arm %s",
             cfg.kill_input, cfg.kill_level, cfg.mission_input, cfg.mission_level, cfg.leak_input, cfg.leak_level,
             cfg.battery_channel, cfg.battery_scale, cfg.battery_warn, cfg.battery_surface, cfg.countdown,
             cfg.restart_on_rearm ? "yes" : "no");
    auv_log_event("arming: %s: %s", auv_arming_state_name(c.arming.state), c.arming.reason);
    publish(&c);
    status = auv_proc_run(p);
    auv_dac_in_t_unsubscribe(lcm, s_in);
    auv_command_t_unsubscribe(lcm, s_cmd);
    auv_behavior_event_t_unsubscribe(lcm, s_ev);
    auv_command_verifier_free(c.commands);
    auv_proc_free(p);
    return status;
}
