/* auv-dac: the only process that talks to the DAC module (Modbus TCP or RTU).
 * THRUST in -> analog outputs; analog inputs -> DAC_IN; DROPPER in -> a pulse
 * on a digital output and the answer on DROPPER_STATUS. Register map:
 * docs/protocols/dac.md; configuration: docs/config/dac.md. */
#include "clock/clock.h"
#include "dac/dac.h"
#include "log/log.h"
#include "proc/proc.h"
#include "safety/safety.h"

#include "dropper.h"
#include "link.h"

#include <auv_dac_in_t.h>
#include <auv_dropper_t.h>
#include <auv_heartbeat_t.h>
#include <auv_thrust_t.h>

#include <stdio.h>
#include <string.h>

typedef struct dac_ctx {
    auv_proc *proc;
    dac_link link;
    dac_dropper dropper;
    bool no_dac;
    int64_t stale_us;
    int64_t last_thrust;      /* clock time of the last THRUST, 0: none yet */
    bool outputs_live;        /* the outputs hold a command (not zeros) */
    int pulse_timer;
    /* The kill interlock: while the kill input reads pulled, every analog output is
     * held at 0 V whatever THRUST says (docs/protocols/dac.md, "Discrete inputs"). */
    auv_safety_config safety;
    bool interlock;           /* safety.kill_interlock */
    bool killed;              /* the kill input read pulled at the last read */
    int64_t *kill_holds;
    int64_t *writes, *reads, *stale_zeroings, *drops, *refusals, *bad_channels;
} dac_ctx;

static void show_link_state(dac_ctx *c)
{
    if (c->no_dac)
        auv_proc_set_state(c->proc, AUV_HEARTBEAT_T_STATE_DEGRADED, "no device (no_dac)");
    else if (c->link.connected)
        auv_proc_set_state(c->proc, AUV_HEARTBEAT_T_STATE_OK, "ok");
    else
        auv_proc_set_state(c->proc, AUV_HEARTBEAT_T_STATE_DEGRADED, "reconnecting");
}

/* Connects when due; a fresh connection has zeroed every output. */
static bool ensure_link(dac_ctx *c)
{
    bool was = c->link.connected;
    bool now = dac_link_poll(&c->link);
    if (now && !was)
        c->outputs_live = false;
    return now;
}

static void on_thrust(const lcm_recv_buf_t *rbuf, const char *channel, const auv_thrust_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    dac_ctx *c = user;
    const auv_dac_map *m = &c->link.map;
    c->last_thrust = auv_clock_now();
    uint16_t regs[AUV_DAC_MAX_OUTPUTS];
    for (int i = 0; i < m->n_outputs; i++)
        regs[i] = auv_dac_output_count(m, 0.0);
    bool live = false;
    for (int i = 0; i < msg->n; i++) {
        int ch = msg->channel[i];
        if (ch < 0 || ch >= m->n_outputs) {
            /* Logged once per run of bad messages, counted always. */
            if ((*c->bad_channels)++ == 0)
                auv_error("THRUST", "thruster %d on channel %d: the module has outputs 0..%d; ignored", i, ch,
                          m->n_outputs - 1);
            continue;
        }
        regs[ch] = auv_dac_output_count(m, c->killed ? 0.0 : msg->voltage[i]);
        live = live || regs[ch] != auv_dac_output_count(m, 0.0);
    }
    if (c->killed)
        (*c->kill_holds)++;
    if (c->no_dac || !ensure_link(c))
        return;
    if (dac_link_write_outputs(&c->link, regs) == 0) {
        (*c->writes)++;
        c->outputs_live = live;
    }
    show_link_state(c);
}

static void publish_status(dac_ctx *c, int32_t sequence, bool accepted, const char *reason)
{
    auv_dropper_t st = {
        .utime = auv_clock_now(),
        .sequence = sequence,
        .markers_left = c->dropper.markers_left,
        .accepted = accepted,
        .reason = (char *)reason,
    };
    auv_dropper_t_publish(auv_proc_lcm(c->proc), "DROPPER_STATUS", &st);
}

static void on_pulse_end(auv_proc *p, void *user)
{
    dac_ctx *c = user;
    auv_proc_remove_timer(p, c->pulse_timer);
    c->pulse_timer = -1;
    dac_dropper_poll(&c->dropper, &c->link, auv_clock_now());
}

static void on_dropper(const lcm_recv_buf_t *rbuf, const char *channel, const auv_dropper_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    dac_ctx *c = user;
    char why[200] = "";
    if (!c->no_dac)
        ensure_link(c);
    if (dac_dropper_request(&c->dropper, &c->link, c->no_dac, why, sizeof why)) {
        (*c->drops)++;
        c->pulse_timer = auv_proc_add_timer(c->proc, c->dropper.pulse_us, on_pulse_end, c);
        auv_log_event("dropper: request %d accepted, output %d on for %.3f s, %d markers left", msg->sequence,
                      c->dropper.output, (double)c->dropper.pulse_us / 1e6, c->dropper.markers_left);
        publish_status(c, msg->sequence, true, "");
    } else {
        (*c->refusals)++;
        auv_warn("dropper", "request %d refused: %s", msg->sequence, why);
        publish_status(c, msg->sequence, false, why);
    }
    show_link_state(c);
}

/* The interlock on a fresh reading: the outputs to 0 V the moment the kill reads pulled. */
static void kill_interlock(dac_ctx *c, const auv_dac_in_t *in)
{
    if (!c->interlock || !in->connected)
        return; /* unread: the last reading holds */
    auv_safety_inputs s;
    auv_safety_decode(&c->safety, in, &s);
    if (s.kill_pulled && !c->killed) {
        c->killed = true;
        if (dac_link_zero_outputs(&c->link) == 0)
            c->outputs_live = false;
        auv_log_event("dac: kill switch pulled (DI%d): every output held at 0 V", c->safety.kill_input);
    } else if (!s.kill_pulled && c->killed) {
        c->killed = false;
        auv_log_event("dac: kill switch in (DI%d): the outputs follow THRUST again", c->safety.kill_input);
    }
}

/* The read tick: inputs to DAC_IN, the kill interlock, the stale-command rule, reconnection. */
static void on_tick(auv_proc *p, void *user)
{
    dac_ctx *c = user;
    const auv_dac_map *m = &c->link.map;
    int64_t now = auv_clock_now();
    auv_dac_in_t in = {.utime = now, .n = 0, .connected = false};
    double volts[AUV_DAC_MAX_INPUTS];
    in.volts = volts;
    if (!c->no_dac && ensure_link(c)) {
        if (c->outputs_live && now - c->last_thrust > c->stale_us) {
            if (dac_link_zero_outputs(&c->link) == 0) {
                (*c->stale_zeroings)++;
                c->outputs_live = false;
                auv_warn("THRUST", "no fresh thrust command for %.2f s: every thruster output set to zero",
                         (double)(now - c->last_thrust) / 1e6);
            }
        }
        uint16_t regs[AUV_DAC_MAX_INPUTS], supply = 0, discrete = 0;
        if (c->link.connected && dac_link_read_inputs(&c->link, regs, &supply, &discrete) == 0) {
            (*c->reads)++;
            in.n = m->n_inputs;
            for (int i = 0; i < m->n_inputs; i++)
                volts[i] = auv_dac_input_volts(m, regs[i]);
            in.supply_voltage = auv_dac_supply_volts(m, supply);
            in.digital_in = (int16_t)discrete;
            in.connected = true;
            kill_interlock(c, &in);
        }
    }
    in.digital_out = (int8_t)c->link.coils;
    auv_dac_in_t_publish(auv_proc_lcm(p), "DAC_IN", &in);
    show_link_state(c);
}

static int configure(dac_ctx *c, auv_proc *p)
{
    const auv_config *cfg = auv_proc_config(p);
    char err[400];
    dac_link *l = &c->link;
    if (auv_dac_map_load(&l->map, cfg, err, sizeof err)) {
        auv_error("config", "%s", err);
        return -1;
    }
    c->no_dac = auv_proc_bool(p, "propulsion.no_dac", false);
    if (auv_safety_load(&c->safety, cfg, l->map.n_discrete, l->map.n_inputs, err, sizeof err)) {
        auv_error("config", "%s", err);
        return -1;
    }
    c->interlock = auv_proc_bool(p, "safety.kill_interlock", true);
    c->killed = c->interlock; /* until the kill input has been read once, nothing is driven */
    const char *device = auv_proc_string(p, "dac.device", "tcp://127.0.0.1:502");
    if (auv_modbus_link_parse(device, &l->addr, err, sizeof err)) {
        const char *where = auv_config_where(cfg, "dac.device");
        auv_error("config", "dac.device (%s): %s", where ? where : "default", err);
        return -1;
    }
    auv_modbus_link_format(&l->addr, l->name, sizeof l->name);
    l->slave = (int)auv_proc_real(p, "dac.slave", 1);
    l->timeout_us = (long)(auv_proc_real(p, "dac.response_timeout", 0.1) * 1e6);
    l->retry_min_us = (int64_t)(auv_proc_real(p, "dac.retry_min", 0.1) * 1e6);
    l->retry_max_us = (int64_t)(auv_proc_real(p, "dac.retry_max", 2.0) * 1e6);
    c->stale_us = (int64_t)(auv_proc_real(p, "dac.stale_timeout", 0.5) * 1e6);
    double rate = auv_proc_real(p, "dac.read_rate", 25);
    c->dropper.output = (int)auv_proc_real(p, "dropper.output", 0);
    c->dropper.pulse_us = (int64_t)(auv_proc_real(p, "dropper.pulse", 0.25) * 1e6);
    c->dropper.markers_left = (int)auv_proc_real(p, "dropper.markers", 2);
    if (l->slave < 0 || l->slave > 247 || !(l->timeout_us >= 1000) || !(l->retry_min_us > 0) ||
        l->retry_max_us < l->retry_min_us || !(c->stale_us > 0) || !(rate >= 1 && rate <= 1000) ||
        c->dropper.output < 0 || c->dropper.output >= l->map.n_coils || !(c->dropper.pulse_us > 0) ||
        c->dropper.markers_left < 0) {
        auv_error("config", "dac/dropper: slave must be 0..247, response_timeout >= 1 ms, 0 < retry_min <= "
                            "retry_max, stale_timeout > 0, read_rate 1..1000 Hz, dropper.output a coil 0..%d, "
                            "pulse > 0, markers >= 0",
                  l->map.n_coils - 1);
        return -1;
    }
    dac_link_init(l);
    l->proc = p;
    l->reconnects = auv_proc_counter(p, "reconnects");
    l->errors = auv_proc_counter(p, "link_errors");
    c->writes = auv_proc_counter(p, "writes");
    c->reads = auv_proc_counter(p, "reads");
    c->stale_zeroings = auv_proc_counter(p, "stale_zeroings");
    c->drops = auv_proc_counter(p, "drops");
    c->refusals = auv_proc_counter(p, "refusals");
    c->bad_channels = auv_proc_counter(p, "bad_channels");
    c->kill_holds = auv_proc_counter(p, "kill_holds");
    c->pulse_timer = -1;
    if (auv_proc_add_timer(p, (int64_t)(1e6 / rate), on_tick, c) < 0)
        return -1;
    auv_info("%s, slave %d, %d outputs, %d inputs, %d discrete inputs, reading at %g Hz; dropper on output %d, "
             "%d markers; kill interlock %s%s",
             l->name, l->slave, l->map.n_outputs, l->map.n_inputs, l->map.n_discrete, rate, c->dropper.output,
             c->dropper.markers_left, c->interlock ? "on" : "off", c->no_dac ? "; no_dac: the module is not used" : "");
    return 0;
}

int main(int argc, char **argv)
{
    auv_proc_spec spec = {.name = "dac", .summary = "the DAC module over Modbus: THRUST and DROPPER in, DAC_IN out"};
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p)
        return status;
    static dac_ctx c;
    c.proc = p;
    if (configure(&c, p)) {
        auv_proc_free(p);
        return 78;
    }
    lcm_t *lcm = auv_proc_lcm(p);
    auv_thrust_t_subscription_t *s_thrust = auv_thrust_t_subscribe(lcm, "THRUST", on_thrust, &c);
    auv_dropper_t_subscription_t *s_drop = auv_dropper_t_subscribe(lcm, "DROPPER", on_dropper, &c);
    if (!c.no_dac)
        ensure_link(&c);
    show_link_state(&c);
    publish_status(&c, 0, true, "ready");
    status = auv_proc_run(p);
    auv_thrust_t_unsubscribe(lcm, s_thrust);
    auv_dropper_t_unsubscribe(lcm, s_drop);

    /* Stopping: the thrusters and the dropper end at zero, even when the link
     * was down (one last attempt, without waiting for the backoff). */
    if (!c.no_dac) {
        bool zeroed = false;
        if (c.link.connected) {
            zeroed = dac_link_zero_outputs(&c.link) == 0;
            for (int i = 0; zeroed && i < c.link.map.n_coils; i++)
                zeroed = dac_link_write_coil(&c.link, i, false) == 0;
        }
        auv_backoff_reset(&c.link.retry); /* one last attempt, now */
        if (!zeroed)
            zeroed = dac_link_poll(&c.link);
        if (zeroed)
            auv_info("stopped: every output set to zero");
        else
            auv_error(c.link.name, "stopping without the module: its outputs may still hold the last command");
        dac_link_close(&c.link);
    }
    auv_proc_free(p);
    return status;
}
