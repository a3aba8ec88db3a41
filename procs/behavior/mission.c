/* The mission: main() queues behaviors; the active one receives enter, think,
 * frame, ping and leave; after leave() the next one enters; an empty queue ends
 * the mission. Everything happens on a TICK that came back through LCM, so that
 * a replay of the log gives the same decisions in the same order. */
#include "behavior.h"

#include "clock/clock.h"
#include "log/log.h"
#include "safety/safety.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void leave_active(mission *m);
static void drop_queue(mission *m);
static void emit_queue(mission *m);

/* The runtime error's first line, for the leave reason ("FILE:LINE: runtime error: ..."). */
static void first_line(const char *s, char *out, size_t len)
{
    size_t n = strcspn(s, "\n");
    if (n >= len) n = len - 1;
    memcpy(out, s, n);
    out[n] = 0;
}

/* Calls a handler of the active behavior if it has one. A runtime error (budget
 * and memory included) is logged with its stack and makes the behavior leave. */
static void call_handler(mission *m, const char *method, int argc, const auv_value *argv)
{
    if (!m->active) return;
    auv_value self = auv_handle_value(m->active);
    if (!auv_vm_has_method(m->vm, self, method, argc)) return;
    int rc = auv_vm_call_method(m->vm, self, method, argc, argv, NULL);
    if (rc == AUV_OK) return;
    const char *err = auv_vm_error(m->vm);
    (*m->errors)++;
    auv_error(m->mission_path, "%s.%s: %s", m->active_name, method, err);
    events_emit(m, "error", m->active_name, err, 0);
    if (!m->leave_requested || !strcmp(m->leave_reason, "done")) {
        char line[200];
        first_line(err, line, sizeof line);
        m->leave_requested = true;
        snprintf(m->leave_reason, sizeof m->leave_reason, "error in %s: %s", method, line);
    }
}

static void robot_and_time(mission *m, auv_value args[2])
{
    args[0] = vehicle_robot(m);
    args[1] = auv_real(events_elapsed_s(m));
}

void mission_end(mission *m, int status, const char *why)
{
    if (m->finished) return;
    m->finished = true;
    m->status = status;
    drop_queue(m);
    vehicle_stop_cameras(m);
    vehicle_idle(m);
    auv_log_event("mission ended: %s (status %d)", why, status);
    events_emit(m, "mission_end", "", why, status);
    auv_proc_stop(m->proc, status);
}

/* Makes the next queued behavior active; ends the mission when there is none. */
static void enter_next(mission *m)
{
    while (!m->finished && !m->active) {
        if (m->queue_len == 0) {
            mission_end(m, 0, "complete");
            return;
        }
        m->active = m->queue[m->queue_head];
        m->queue_head = (m->queue_head + 1) % MAX_QUEUE;
        m->queue_len--;
        m->leave_requested = false;
        m->leave_reason[0] = 0;
        auv_vm_format(m->vm, auv_handle_value(m->active), m->active_name, sizeof m->active_name);
        auv_log_event("enter %s", m->active_name);
        events_emit(m, "enter", m->active_name, "", 0);
        emit_queue(m);
        auv_value args[2];
        robot_and_time(m, args);
        call_handler(m, "onEnter", 2, args);
        if (m->leave_requested) leave_active(m); /* left at once, or failed in onEnter: try the next */
    }
}

/* The active behavior leaves: onLeave, the event, its cameras off. */
static void leave_active(mission *m)
{
    char reason[256];
    snprintf(reason, sizeof reason, "%s", m->leave_reason);
    auv_value args[2];
    robot_and_time(m, args);
    call_handler(m, "onLeave", 2, args);
    auv_log_event("leave %s: %s", m->active_name, reason);
    events_emit(m, "leave", m->active_name, reason, 0);
    vehicle_stop_cameras(m);
    auv_vm_release(m->vm, m->active);
    m->active = NULL;
}

static void leave_if_asked(mission *m)
{
    if (!m->active || !m->leave_requested) return;
    leave_active(m);
    enter_next(m);
}

int mission_load(mission *m)
{
    if (auv_vm_load_file(m->vm, m->mission_path) != AUV_OK) {
        auv_error(m->mission_path, "the mission does not compile:\n%s", auv_vm_error(m->vm));
        fprintf(stderr, "%s\n", auv_vm_error(m->vm));
        return -1;
    }
    if (!auv_vm_has_function(m->vm, "main", 0)) {
        auv_error(m->mission_path, "the mission has no main()");
        return -1;
    }
    return 0;
}

static pending_input *find_input(mission *m, const char *channel, int32_t seq, int64_t utime)
{
    for (int i = 0; i < m->n_pending; i++) {
        pending_input *p = &m->pending[i];
        if (p->msg && p->sequence == seq && p->utime == utime && !strcmp(p->channel, channel)) return p;
    }
    return NULL;
}

void mission_free_input(const char *channel, void *msg)
{
    if (!strcmp(channel, "PING")) auv_ping_t_destroy(msg);
    else if (!strcmp(channel, "COMMAND")) auv_command_t_destroy(msg);
    else if (!strcmp(channel, "ARMING")) auv_arming_t_destroy(msg);
    else if (!strcmp(channel, "DROPPER_STATUS")) auv_dropper_t_destroy(msg);
    else if (!strcmp(channel, "HEARTBEAT")) auv_heartbeat_t_destroy(msg);
    else auv_frame_event_t_destroy(msg);
}

void mission_drop_input(mission *m, pending_input *p)
{
    mission_free_input(p->channel, p->msg);
    size_t after = (size_t)(m->n_pending - 1 - (p - m->pending));
    memmove(p, p + 1, after * sizeof *p);
    m->n_pending--;
}

/* The behaviors still queued, one a line, in a "queue" event (the console shows it). */
static void emit_queue(mission *m)
{
    char text[2048] = "", name[160];
    size_t used = 0;
    for (int i = 0; i < m->queue_len && used + 1 < sizeof text; i++) {
        auv_vm_format(m->vm, auv_handle_value(m->queue[(m->queue_head + i) % MAX_QUEUE]), name, sizeof name);
        int n = snprintf(text + used, sizeof text - used, "%s%s", i ? "\n" : "", name);
        if (n < 0) break;
        used += (size_t)n;
    }
    events_emit(m, "queue", m->active ? m->active_name : "", text, m->queue_len);
}

static void drop_queue(mission *m)
{
    while (m->queue_len) { /* behaviors that never ran */
        auv_vm_release(m->vm, m->queue[m->queue_head]);
        m->queue_head = (m->queue_head + 1) % MAX_QUEUE;
        m->queue_len--;
    }
}

/* The abort, whoever asked (the operator's COMMAND, the arming state's leak, battery or
 * operator abort): the active behavior leaves with `why`, the queue is dropped, the vehicle
 * surfaces; the mission ends once it is at the surface (mission_on_tick). */
static void mission_abort(mission *m, const char *why)
{
    if (!m->started) {
        char text[260];
        snprintf(text, sizeof text, "%s before the start", why);
        mission_end(m, MISSION_ABORTED, text);
        return;
    }
    if (m->aborting) return;
    m->aborting = true;
    snprintf(m->abort_why, sizeof m->abort_why, "%s", why);
    m->abort_utime = m->event_utime;
    if (m->active) {
        m->leave_requested = true;
        snprintf(m->leave_reason, sizeof m->leave_reason, "%s", why);
        leave_active(m);
    }
    drop_queue(m);
    emit_queue(m);
    vehicle_surface(m);
}

/* The kill switch: the mission ends, or with restart_on_rearm it is loaded again and
 * waits for the arming state to say running again, to start from main(). */
static void mission_killed(mission *m, const char *why)
{
    if (m->active) {
        m->leave_requested = true;
        snprintf(m->leave_reason, sizeof m->leave_reason, "killed: %s", why);
        leave_active(m);
    }
    drop_queue(m);
    emit_queue(m);
    if (!m->restart_on_rearm) {
        char text[260];
        snprintf(text, sizeof text, "killed: %s", why);
        mission_end(m, MISSION_KILLED, text);
        return;
    }
    vehicle_stop_cameras(m);
    vehicle_idle(m);
    m->have_request = false;
    m->started = m->aborting = false;
    m->time_limit_s = 0;
    auv_vm_free(m->vm);
    m->vm = auv_vm_new(&m->vm_options);
    if (!m->vm || vehicle_register(m) || native_behaviors_register(m) || mission_load(m) != 0) {
        (*m->errors)++;
        auv_error(m->mission_path, "cannot load the mission again after the kill");
        m->vm = m->vm ? m->vm : auv_vm_new(&m->vm_options);
        mission_end(m, 70, "killed, and the mission could not be loaded again");
        return;
    }
    auv_log_event("mission %s loaded again: it starts from main() when re-armed", m->mission_path);
    events_emit(m, "decision", "", "killed: the mission starts again from the start when re-armed", 0);
}

/* What `text` says without a trailing ": surfacing" (the arming state's reasons end so). */
static void without_surfacing(const char *text, char *out, size_t len)
{
    size_t n = strlen(text);
    const char *tail = ": surfacing";
    size_t t = strlen(tail);
    if (n >= t && !strcmp(text + n - t, tail)) n -= t;
    snprintf(out, len, "%.*s", (int)n, text);
}

static void on_arming(mission *m, const auv_arming_t *a)
{
    int before = m->arming_state;
    m->arming_state = a->state;
    snprintf(m->arming_reason, sizeof m->arming_reason, "%s", a->reason ? a->reason : "");
    if (a->state == before) return;
    char text[300];
    snprintf(text, sizeof text, "%s: %s", auv_arming_state_name(a->state), m->arming_reason);
    auv_log_event("arming %s", text);
    events_emit(m, "arming", m->active ? m->active_name : "", text, a->state);
    if (!m->arming_required || m->finished) return;
    char why[200];
    if (a->state == AUV_ARMING_ABORTED) {
        without_surfacing(m->arming_reason, why, sizeof why);
        mission_abort(m, why);
    } else if (a->state == AUV_ARMING_KILLED) {
        mission_killed(m, m->arming_reason);
    }
}

static void on_heartbeat(mission *m, const auv_heartbeat_t *h)
{
    if (!h->name) return;
    int i = 0;
    while (i < m->n_health && strcmp(m->health[i].name, h->name)) i++;
    if (i == m->n_health) {
        if (m->n_health == MAX_DEVICES) return;
        m->n_health++;
        snprintf(m->health[i].name, sizeof m->health[i].name, "%s", h->name);
    }
    m->health[i].state = h->state;
    snprintf(m->health[i].status, sizeof m->health[i].status, "%s", h->status ? h->status : "");
    m->health[i].utime = h->utime;
}

void mission_on_status(mission *m, const char *channel, const void *msg)
{
    if (!strcmp(channel, "ARMING")) {
        on_arming(m, msg);
    } else if (!strcmp(channel, "DROPPER_STATUS")) {
        const auv_dropper_t *d = msg;
        m->have_dropper = true;
        m->markers_left = d->markers_left;
        if (d->sequence != 0) /* 0: the dac process's "ready" at start, no drop */
            snprintf(m->last_drop, sizeof m->last_drop, "%s%s", d->accepted ? "accepted" : "refused: ",
                     d->accepted ? "" : (d->reason ? d->reason : ""));
    } else if (!strcmp(channel, "HEARTBEAT")) {
        on_heartbeat(m, msg);
    }
}

static void mission_command(mission *m, const auv_command_t *c)
{
    auv_log_event("operator command %s %s (counter %lld)", c->name, c->argument, (long long)c->counter);
    if (!strcmp(c->name, "abort")) {
        char text[96];
        snprintf(text, sizeof text, "abort (counter %lld): surfacing", (long long)c->counter);
        events_emit(m, "command", m->active ? m->active_name : "", text, 0);
        /* The arming process aborts on the same command (propulsion surfaces on its word);
         * the mission does not wait for it. */
        mission_abort(m, "aborted by the operator");
    } else if (!strcmp(c->name, "start")) {
        char text[96];
        bool now = m->wait_for_start && !m->started && !m->start_commanded;
        snprintf(text, sizeof text, "start (counter %lld): %s", (long long)c->counter,
                 now ? "starting the mission" : m->started ? "already running" : "not waiting for a start");
        events_emit(m, "command", "", text, 0);
        if (now) m->start_commanded = true;
    }
}

static void dispatch_input(mission *m, pending_input *p)
{
    if (!strcmp(p->channel, "COMMAND")) {
        if (!m->finished) mission_command(m, p->msg);
        return;
    }
    if (!strcmp(p->channel, "ARMING") || !strcmp(p->channel, "DROPPER_STATUS") || !strcmp(p->channel, "HEARTBEAT")) {
        if (!m->finished) mission_on_status(m, p->channel, p->msg);
        return;
    }
    if (m->finished || !m->active) return;
    auv_value args[4];
    robot_and_time(m, args);
    if (!strcmp(p->channel, "PING")) {
        args[2] = vehicle_ping(m, p->msg);
        call_handler(m, "onPing", 3, args);
    } else {
        const auv_frame_event_t *f = p->msg;
        bool front = !strcmp(f->camera, "front");
        if (!(front ? m->front_on : m->down_on)) return; /* a camera this behavior did not start */
        auv_vm_string(m->vm, f->camera, strlen(f->camera), &args[2]);
        auv_handle *cam = auv_vm_hold(m->vm, args[2]);
        args[3] = vehicle_image(m, f);
        args[2] = auv_handle_value(cam);
        call_handler(m, "onFrame", 4, args);
        auv_vm_release(m->vm, cam);
    }
    leave_if_asked(m);
}

/* The frames, pings and commands the tick names, in its order. */
static void run_inputs(mission *m, const auv_tick_t *tick)
{
    for (int i = 0; i < tick->n_inputs && !m->finished; i++) {
        pending_input *p = find_input(m, tick->input_channel[i], tick->input_sequence[i], tick->input_utime[i]);
        if (!p) {
            (*m->dropped_inputs)++;
            auv_warn(tick->input_channel[i], "tick %d names input %d that never arrived", tick->sequence,
                     tick->input_sequence[i]);
            continue;
        }
        dispatch_input(m, p);
        mission_drop_input(m, p);
    }
}

static void write_state_log(mission *m)
{
    const auv_vehicle_state_t *s = &m->robot;
    auv_log_state("t %.3f pos %.3f %.3f %.3f vel %.3f %.3f %.3f alt %.3f altvel %.3f heading %.4f angvel %.4f valid %d%d%d%d",
                  events_elapsed_s(m), s->position[0], s->position[1], s->position[2],
                  s->velocity[0], s->velocity[1], s->velocity[2], s->altitude, s->altitude_rate, s->heading,
                  s->angular_velocity, s->position_valid, s->velocity_valid, s->depth_valid, s->altitude_valid);
}

void mission_on_tick(mission *m, const auv_tick_t *tick)
{
    if (m->finished) return;
    (*m->ticks)++;
    *m->vm_bytes = (int64_t)auv_vm_memory(m->vm);
    m->event_utime = tick->utime;
    m->robot = tick->state;
    bool inputs_done = false;
    bool waiting = m->wait_for_start && !m->start_commanded;
    bool unarmed = m->arming_required && m->arming_state != AUV_ARMING_RUNNING;
    if (!m->started && (waiting || unarmed)) {
        /* Waiting for the operator's start, or for the arming state to say running: only
         * commands and the status count; frames and pings go. */
        run_inputs(m, tick);
        inputs_done = true;
        waiting = m->wait_for_start && !m->start_commanded;
        unarmed = m->arming_required && m->arming_state != AUV_ARMING_RUNNING;
        if (m->finished || waiting || unarmed) return;
    }
    if (!m->started) {
        m->started = true;
        m->start_utime = tick->utime;
        auv_log_event("mission %s: main()", m->mission_path);
        events_emit(m, "mission_start", "", m->mission_path, 0);
        if (auv_vm_call(m->vm, "main", 0, NULL, NULL) != AUV_OK) {
            (*m->errors)++;
            auv_error(m->mission_path, "main(): %s", auv_vm_error(m->vm));
            events_emit(m, "error", "main", auv_vm_error(m->vm), 0);
        }
        emit_queue(m);
        enter_next(m);
    }
    write_state_log(m);
    if (tick->sequence % 10 == 9) vehicle_restate(m);
    if (m->aborting) {
        /* Surfacing after the operator's abort; the abort has its own time limit. */
        if (!inputs_done) run_inputs(m, tick);
        const auv_vehicle_state_t *s = &m->robot;
        double since = ((double)m->event_utime - (double)m->abort_utime) * 1e-6;
        char text[300];
        if (s->depth_valid && s->depth < m->abort_surface_depth) {
            snprintf(text, sizeof text, "%s: at the surface", m->abort_why);
            mission_end(m, MISSION_ABORTED, text);
        } else if (since > m->abort_timeout_s) {
            snprintf(text, sizeof text, "%s: not at the surface after the abort's time limit", m->abort_why);
            mission_end(m, MISSION_ABORTED, text);
        }
        return;
    }
    if (m->time_limit_s > 0 && events_elapsed_s(m) > m->time_limit_s) {
        char why[64];
        snprintf(why, sizeof why, "time limit of %g s", m->time_limit_s);
        if (m->active) {
            m->leave_requested = true;
            snprintf(m->leave_reason, sizeof m->leave_reason, "%s", why);
            leave_active(m);
        }
        mission_end(m, 124, why);
        return;
    }
    if (!inputs_done) run_inputs(m, tick);
    if (m->finished || !m->active || m->aborting) return;
    auv_value args[2];
    robot_and_time(m, args);
    call_handler(m, "onThink", 2, args);
    leave_if_asked(m);
}
