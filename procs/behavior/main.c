/* auv-behavior: hosts the script VM and runs the mission.
 *
 * Live: a 100 ms timer publishes TICK with the latest STATE and the frames and
 * pings received since the last tick; the handlers run when that TICK comes back
 * through LCM. Replay of the log (--lcm-url file://LOG?speed=0 --replay-out FILE):
 * the ticks, states, frames and pings come from the log, no timer runs, and the
 * decisions go into FILE (an LCM log) to be compared with the recorded ones. Replay
 * of its journal (--replay-in): as live, on the journal's instants (lib/proc). */
#include "behavior.h"

#include "clock/clock.h"
#include "log/log.h"

#include <auv_heartbeat_t.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TICK_PERIOD_US 100000

typedef struct {
    const char *mission;
    const char *replay_out;
    double budget;
    bool check;
} options;

static int on_option(void *user, const char *opt, const char *arg)
{
    options *o = user;
    if (!strcmp(opt, "--check")) {
        o->check = true;
        return 1;
    }
    if (!strcmp(opt, "--mission") || !strcmp(opt, "--budget")) {
        if (!arg) {
            fprintf(stderr, "auv-behavior: %s needs a value\n", opt);
            return -1;
        }
        if (!strcmp(opt, "--mission")) o->mission = arg;
        else o->budget = strtod(arg, NULL);
        return 2;
    }
    return 0;
}

static bool status_channel(const char *channel)
{
    return !strcmp(channel, "ARMING") || !strcmp(channel, "DROPPER_STATUS") || !strcmp(channel, "HEARTBEAT");
}

/* Replay from the log: the log holds the status messages from before this behavior
 * started (and, of ARMING, every repetition), which no tick names; they go once 1 s older
 * than the newest, so that they do not crowd out the inputs the ticks name (live, the
 * next tick names every input kept). */
#define STATUS_KEPT_US 1000000

static void let_old_status_go(mission *m, int64_t utime)
{
    for (int i = 0; i < m->n_pending;) {
        pending_input *p = &m->pending[i];
        if (status_channel(p->channel) && p->utime < utime - STATUS_KEPT_US) {
            mission_drop_input(m, p);
        } else {
            i++;
        }
    }
}

static void keep_input(mission *m, const char *channel, int32_t seq, int64_t utime, void *copy)
{
    if (m->replay && status_channel(channel)) let_old_status_go(m, utime);
    if (m->n_pending == MAX_PENDING) {
        /* The oldest unnamed input goes: a behavior that cannot keep up sees the newest frames. */
        (*m->dropped_inputs)++;
        for (int i = 0; i < m->n_pending; i++) {
            if (!m->pending[i].named || m->replay) {
                mission_drop_input(m, &m->pending[i]);
                break;
            }
        }
        if (m->n_pending == MAX_PENDING) {
            mission_free_input(channel, copy);
            return;
        }
    }
    pending_input *p = &m->pending[m->n_pending++];
    snprintf(p->channel, sizeof p->channel, "%s", channel);
    p->sequence = seq;
    p->utime = utime;
    p->msg = copy;
    p->named = false;
}

static bool tick_ready(mission *m, const auv_tick_t *t)
{
    for (int i = 0; i < t->n_inputs; i++) {
        bool found = false;
        for (int j = 0; j < m->n_pending && !found; j++)
            found = m->pending[j].sequence == t->input_sequence[i] && m->pending[j].utime == t->input_utime[i] &&
                    !strcmp(m->pending[j].channel, t->input_channel[i]);
        if (!found) return false;
    }
    return true;
}

/* Replay: a tick may be recorded before an input it names (the frames' group has a
 * logger of its own, merged by receive times): it waits for it, and the ticks after it
 * wait behind it, but for at most MAX_HELD_TICKS ticks; then the oldest runs without
 * what is missing. force runs every held tick (the log's end). */
static void run_held_ticks(mission *m, bool force)
{
    int done = 0;
    while (done < m->n_held && (force || tick_ready(m, m->held[done]))) {
        mission_on_tick(m, m->held[done]);
        auv_tick_t_destroy(m->held[done]);
        done++;
    }
    memmove(m->held, m->held + done, (size_t)(m->n_held - done) * sizeof m->held[0]);
    m->n_held -= done;
}

static void hold_tick(mission *m, const auv_tick_t *t)
{
    if (m->n_held == MAX_HELD_TICKS) {
        auv_warn("TICK", "tick %d: an input it names is not in the log %d ticks later: run without it",
                 m->held[0]->sequence, MAX_HELD_TICKS);
        mission_on_tick(m, m->held[0]);
        auv_tick_t_destroy(m->held[0]);
        memmove(m->held, m->held + 1, (size_t)(m->n_held - 1) * sizeof m->held[0]);
        m->n_held--;
    }
    m->held[m->n_held++] = auv_tick_t_copy(t);
    run_held_ticks(m, false);
}

/* One of the last 16 this process published (more than one may be on its way
 * back when the process is slow). */
static bool own_tick(const mission *m, const auv_tick_t *t)
{
    return t->sequence >= 0 && t->sequence < m->tick_seq && m->tick_seq - t->sequence <= 16 &&
           m->tick_utime[t->sequence % 16] == t->utime;
}

static void on_tick(const lcm_recv_buf_t *rbuf, const char *channel, const auv_tick_t *msg, void *user)
{
    (void)rbuf; (void)channel;
    mission *m = user;
    /* Live, the mission runs on the ticks this process published, heard back
     * from the bus (so that the log holds them); another publisher's TICK (a
     * second behavior, a stray replay, garbage) is not obeyed. */
    if (!m->replay && !own_tick(m, msg)) {
        if ((*m->foreign_ticks)++ == 0)
            auv_error("TICK", "a tick this behavior did not publish (sequence %d): ignored, and counted in "
                              "the heartbeat",
                      msg->sequence);
        return;
    }
    auv_clock_observe(msg->utime);
    if (m->replay && (m->n_held || !tick_ready(m, msg))) {
        hold_tick(m, msg);
        return;
    }
    mission_on_tick(m, msg);
}

static void on_state(const lcm_recv_buf_t *rbuf, const char *channel, const auv_vehicle_state_t *msg, void *user)
{
    (void)rbuf; (void)channel;
    mission *m = user;
    auv_clock_observe(msg->utime);
    m->state = *msg;
}

static void on_frame(const lcm_recv_buf_t *rbuf, const char *channel, const auv_frame_event_t *msg, void *user)
{
    (void)rbuf;
    mission *m = user;
    auv_clock_observe(msg->utime);
    keep_input(m, channel, msg->sequence, msg->utime, auv_frame_event_t_copy(msg));
    run_held_ticks(m, false);
}

static void on_ping(const lcm_recv_buf_t *rbuf, const char *channel, const auv_ping_t *msg, void *user)
{
    (void)rbuf;
    mission *m = user;
    auv_clock_observe(msg->utime);
    keep_input(m, channel, msg->sequence, msg->utime, auv_ping_t_copy(msg));
    run_held_ticks(m, false);
}

/* An operator's command: verified when it arrives (live), then, like a frame, acted
 * on when a tick names it, so a replay decides the same. In replay the recorded tick
 * is the record of what was accepted: the command is not verified again. */
static void on_command(const lcm_recv_buf_t *rbuf, const char *channel, const auv_command_t *msg, void *user)
{
    (void)rbuf;
    mission *m = user;
    if (!msg->name || (strcmp(msg->name, "abort") && strcmp(msg->name, "start"))) return; /* not the behavior's */
    if (!m->replay && !auv_command_accept(m->commands, msg)) return;
    keep_input(m, channel, (int32_t)msg->counter, msg->utime, auv_command_t_copy(msg));
    run_held_ticks(m, false);
}

/* The vehicle's status, which behaviors read: kept, like a frame, until a tick names it,
 * so a replay reads the same. ARMING comes ten times a second: only a change is kept. */
static void on_arming(const lcm_recv_buf_t *rbuf, const char *channel, const auv_arming_t *msg, void *user)
{
    (void)rbuf;
    mission *m = user;
    auv_clock_observe(msg->utime);
    /* Replayed from the log, every one: the ticks say which were kept live. */
    if (!m->replay && msg->state == m->arming_kept_state && msg->since == m->arming_kept_since) return;
    m->arming_kept_state = msg->state;
    m->arming_kept_since = msg->since;
    keep_input(m, channel, msg->state, msg->utime, auv_arming_t_copy(msg));
    run_held_ticks(m, false);
}

static void on_dropper_status(const lcm_recv_buf_t *rbuf, const char *channel, const auv_dropper_t *msg, void *user)
{
    (void)rbuf;
    mission *m = user;
    auv_clock_observe(msg->utime);
    keep_input(m, channel, msg->sequence, msg->utime, auv_dropper_t_copy(msg));
    run_held_ticks(m, false);
}

static void on_heartbeat(const lcm_recv_buf_t *rbuf, const char *channel, const auv_heartbeat_t *msg, void *user)
{
    (void)rbuf;
    mission *m = user;
    keep_input(m, channel, msg->pid, msg->utime, auv_heartbeat_t_copy(msg));
    run_held_ticks(m, false);
}

/* Live only: the tick that drives everything, published for itself (and the log). */
static void publish_tick(auv_proc *p, void *user)
{
    (void)p;
    mission *m = user;
    int n = 0;
    char *channels[MAX_PENDING];
    int32_t seqs[MAX_PENDING];
    int64_t utimes[MAX_PENDING];
    for (int i = 0; i < m->n_pending; i++) {
        pending_input *in = &m->pending[i];
        if (in->named) continue;
        in->named = true;
        channels[n] = in->channel;
        seqs[n] = in->sequence;
        utimes[n] = in->utime;
        n++;
    }
    int64_t now = auv_clock_now();
    m->tick_utime[m->tick_seq % 16] = now;
    auv_tick_t t = {
        .utime = now,
        .sequence = m->tick_seq++,
        .state = m->state,
        .n_inputs = n,
        .input_channel = channels,
        .input_sequence = seqs,
        .input_utime = utimes,
    };
    if (auv_tick_t_publish(m->out, "TICK", &t) != 0 && (*m->publish_failures)++ == 0)
        auv_error("TICK", "publishing the tick failed (the bus refused it); counted in the heartbeat");
}

int main(int argc, char **argv)
{
    options o = {0};
    auv_proc_spec spec = {
        .name = "behavior",
        .summary = "runs the mission: the script VM, its behaviors and their events",
        .options_help = "  --mission FILE.auv     the mission (default: behavior.mission in the configuration)\n"
                        "  --budget N             instructions per handler call (default behavior.budget)\n"
                        "  --check                compile the mission with the vehicle's built-ins, report, exit\n",
        .option = on_option,
        .user = &o,
    };
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p) return status;
    /* --replay-out (lib/proc's): the decisions go to FILE (an LCM log) instead of the bus. */
    o.replay_out = auv_proc_replay_out(p);

    mission m;
    memset(&m, 0, sizeof m);
    m.proc = p;
    m.mission_path = o.mission ? o.mission : auv_proc_string(p, "behavior.mission", NULL);
    /* Replayed from its journal (--replay-in), the behavior runs as it did live: its
     * timer and its ticks as the journal has them, its publications to the replay's
     * outputs (lib/proc). Replayed from the log alone, it runs on the recorded ticks. */
    m.replay = o.replay_out != NULL && !auv_proc_replaying(p);
    m.errors = auv_proc_counter(p, "errors");
    m.ticks = auv_proc_counter(p, "ticks");
    m.dropped_inputs = auv_proc_counter(p, "dropped_inputs");
    m.publish_failures = auv_proc_counter(p, "publish_failures");
    m.foreign_ticks = auv_proc_counter(p, "foreign_ticks");
    m.vm_bytes = auv_proc_counter(p, "vm_bytes");
    m.wait_for_start = auv_proc_bool(p, "behavior.wait_for_start", false);
    m.abort_surface_depth = auv_proc_real(p, "behavior.abort_surface_depth", 0.15);
    m.abort_timeout_s = auv_proc_real(p, "behavior.abort_timeout", 120);
    /* With the arming process on, the mission starts when it says running (docs/running.md). */
    m.arming_required = auv_proc_bool(p, "devices.arming", false);
    m.restart_on_rearm = auv_proc_bool(p, "safety.restart_on_rearm", false);
    m.arming_state = m.arming_kept_state = -1;
    if (!m.mission_path) {
        auv_error("behavior", "no mission: give --mission FILE.auv or behavior.mission in the configuration");
        auv_proc_free(p);
        return 64;
    }
    lcm_t *lcm = auv_proc_lcm(p);
    if (m.replay) {
        char url[4200];
        snprintf(url, sizeof url, "file://%s?mode=w", o.replay_out);
        auv_clock_set_replay(true);
        m.out = lcm_create(url);
        if (!m.out) {
            auv_error(o.replay_out, "cannot write the replay's decisions");
            auv_proc_free(p);
            return 73;
        }
    } else {
        m.out = lcm;
    }
    double budget = o.budget > 0 ? o.budget : auv_proc_real(p, "behavior.budget", 20e6);
    auv_vm_options vo = {
        .budget = (uint64_t)budget,
        .memory_limit = (size_t)(auv_proc_real(p, "behavior.memory_mb", 64) * 1048576.0),
        .max_depth = (int)auv_proc_real(p, "behavior.max_depth", 200),
        .print = vehicle_print_fn(),
        .print_ud = &m,
    };
    m.vm_options = vo;
    m.vm = auv_vm_new(&vo);
    status = 70;
    if (!m.vm || vehicle_register(&m) || native_behaviors_register(&m)) {
        auv_error("behavior", "cannot set up the script VM: %s", m.vm ? auv_vm_error(m.vm) : "out of memory");
    } else if (mission_load(&m) != 0) {
        status = 65;
    } else if (o.check) {
        printf("%s: compiles\n", m.mission_path);
        status = 0;
    } else {
        auv_tick_t_subscription_t *s_tick = auv_tick_t_subscribe(lcm, "TICK", on_tick, &m);
        auv_vehicle_state_t_subscription_t *s_state = auv_vehicle_state_t_subscribe(lcm, "STATE", on_state, &m);
        lcm_t *frames = auv_proc_frames_lcm(p); /* the cameras' events travel on the frames' group */
        auv_frame_event_t_subscription_t *s_front = auv_proc_subscribe_frames(p, "FRAME_FRONT", on_frame, &m);
        auv_frame_event_t_subscription_t *s_down = auv_proc_subscribe_frames(p, "FRAME_DOWN", on_frame, &m);
        auv_ping_t_subscription_t *s_ping = auv_ping_t_subscribe(lcm, "PING", on_ping, &m);
        if (!m.replay) m.commands = auv_command_verifier_for(p);
        auv_command_t_subscription_t *s_command = auv_command_t_subscribe(lcm, "COMMAND", on_command, &m);
        auv_arming_t_subscription_t *s_arming = auv_arming_t_subscribe(lcm, "ARMING", on_arming, &m);
        auv_dropper_t_subscription_t *s_dropper = auv_dropper_t_subscribe(lcm, "DROPPER_STATUS", on_dropper_status, &m);
        auv_heartbeat_t_subscription_t *s_hb = auv_heartbeat_t_subscribe(lcm, "HEARTBEAT", on_heartbeat, &m);
        if (!m.replay) auv_proc_add_timer(p, TICK_PERIOD_US, publish_tick, &m);
        status = auv_proc_run(p);
        run_held_ticks(&m, true); /* the log ended: what is missing will not come */
        if (!m.finished) mission_end(&m, status ? status : 143, "stopped before the mission ended");
        status = m.status;
        auv_tick_t_unsubscribe(lcm, s_tick);
        auv_vehicle_state_t_unsubscribe(lcm, s_state);
        auv_frame_event_t_unsubscribe(frames, s_front);
        auv_frame_event_t_unsubscribe(frames, s_down);
        auv_ping_t_unsubscribe(lcm, s_ping);
        auv_command_t_unsubscribe(lcm, s_command);
        auv_arming_t_unsubscribe(lcm, s_arming);
        auv_dropper_t_unsubscribe(lcm, s_dropper);
        auv_heartbeat_t_unsubscribe(lcm, s_hb);
    }
    for (int i = 0; i < m.n_pending; i++) mission_free_input(m.pending[i].channel, m.pending[i].msg);
    auv_command_verifier_free(m.commands);
    for (int i = 0; i < m.n_held; i++) auv_tick_t_destroy(m.held[i]);
    if (m.vm) auv_vm_free(m.vm);
    if (m.replay && m.out) lcm_destroy(m.out);
    auv_proc_free(p);
    return status;
}
