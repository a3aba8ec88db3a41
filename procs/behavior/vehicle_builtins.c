/* The vehicle built-ins scripts call, and the native types they see (robot,
 * image, camera, ping, bin). Every command goes out through mission.out: the
 * bus when live, a log file in replay, so a replay's decisions can be compared. */
#include "behavior.h"

#include "log/log.h"
#include "safety/safety.h"

#include <auv_camera_cmd_t.h>
#include <auv_dropper_t.h>
#include <auv_waypoint_t.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef struct { auv_vehicle_state_t s; } robot_data;
typedef struct { auv_frame_event_t *frame; } image_data;
typedef struct { auv_ping_t *ping; } ping_data;
typedef struct { auv_detection_t d; } bin_data;

static mission *M(void *ud) { return ud; }


static int want_real(auv_vm *vm, const char *fn, int i, auv_value v, double *out)
{
    if (v.type != AUV_REAL) return auv_vm_raise(vm, "%s: argument %d must be a real, not %s", fn, i + 1, auv_vm_type_name(vm, v));
    *out = v.u.n;
    return AUV_OK;
}

static int want_vector(auv_vm *vm, const char *fn, int i, auv_value v, double out[3])
{
    if (v.type != AUV_VECTOR)
        return auv_vm_raise(vm, "%s: argument %d must be a vector, not %s", fn, i + 1, auv_vm_type_name(vm, v));
    out[0] = v.u.n;
    out[1] = v.y;
    out[2] = v.z;
    return AUV_OK;
}

/* ---------------------------------------------------------------- commands */

static void send_waypoint(mission *m, int8_t mode, const double pos[3], double heading, double depth,
                          const double vel[3], double yaw_rate)
{
    auv_waypoint_t w;
    memset(&w, 0, sizeof w);
    w.utime = m->event_utime;
    w.mode = mode;
    if (pos) memcpy(w.position, pos, sizeof w.position);
    if (vel) memcpy(w.velocity, vel, sizeof w.velocity);
    w.heading = heading;
    w.depth = depth;
    w.yaw_rate = yaw_rate;
    w.source = (char *)auv_proc_name(m->proc);
    w.sequence = ++m->out_seq;
    auv_waypoint_t_publish(m->out, "WAYPOINT", &w);
    m->last_request = w;
    m->last_request.source = NULL; /* set again when restated: it points at the process name */
    m->have_request = true;
}

void vehicle_restate(mission *m)
{
    if (m->have_request) {
        auv_waypoint_t w = m->last_request;
        w.source = (char *)auv_proc_name(m->proc);
        auv_waypoint_t_publish(m->out, "WAYPOINT", &w);
    }
    const char *names[2] = {"front", "down"};
    int modes[2] = {m->front_mode, m->down_mode};
    for (int i = 0; i < 2; i++) {
        if (modes[i] == AUV_CAMERA_CMD_T_MODE_OFF) continue;
        auv_camera_cmd_t c = {.utime = m->event_utime, .camera = (char *)names[i], .mode = (int8_t)modes[i], .rate = 0, .save = 0};
        auv_camera_cmd_t_publish(m->out, "CAMERA_CMD", &c);
    }
}

void vehicle_set_waypoint(mission *m, const double pos[3], double heading)
{
    send_waypoint(m, AUV_WAYPOINT_T_MODE_WAYPOINT, pos, heading, -pos[2], NULL, 0);
    auv_log_event("setWaypoint [%g, %g, %g] heading %g", pos[0], pos[1], pos[2], heading);
}

void vehicle_hold_depth(mission *m, double depth, double heading)
{
    double here[3] = {m->robot.position[0], m->robot.position[1], -depth};
    send_waypoint(m, AUV_WAYPOINT_T_MODE_HOLD, here, heading, depth, NULL, 0);
    auv_log_event("holdDepth %g heading %g", depth, heading);
}

static int bi_set_waypoint(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    double p[3] = {0}, h = 0;
    int rc;
    if ((rc = want_vector(vm, "setWaypoint", 0, argv[0], p)) || (rc = want_real(vm, "setWaypoint", 1, argv[1], &h))) return rc;
    vehicle_set_waypoint(M(ud), p, h);
    return AUV_OK;
}

static int bi_hold_depth(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    double d = 0, h = 0;
    int rc;
    if ((rc = want_real(vm, "holdDepth", 0, argv[0], &d)) || (rc = want_real(vm, "holdDepth", 1, argv[1], &h))) return rc;
    vehicle_hold_depth(M(ud), d, h);
    return AUV_OK;
}

static int bi_set_velocity(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    double v[3] = {0}, yaw = 0, d = 0;
    int rc;
    if ((rc = want_vector(vm, "setVelocity", 0, argv[0], v)) || (rc = want_real(vm, "setVelocity", 1, argv[1], &yaw)) ||
        (rc = want_real(vm, "setVelocity", 2, argv[2], &d)))
        return rc;
    mission *m = M(ud);
    send_waypoint(m, AUV_WAYPOINT_T_MODE_VELOCITY, NULL, m->robot.heading, d, v, yaw);
    auv_log_event("setVelocity [%g, %g] yaw rate %g depth %g", v[0], v[1], yaw, d);
    return AUV_OK;
}

static int bi_surface(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv; (void)ret;
    vehicle_surface(M(ud));
    return AUV_OK;
}

void vehicle_surface(mission *m)
{
    send_waypoint(m, AUV_WAYPOINT_T_MODE_SURFACE, m->robot.position, m->robot.heading, 0, NULL, 0);
    auv_log_event("surface");
}

void vehicle_idle(mission *m)
{
    send_waypoint(m, AUV_WAYPOINT_T_MODE_IDLE, NULL, 0, 0, NULL, 0);
}

static int bi_idle(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv; (void)ret;
    vehicle_idle(M(ud));
    auv_log_event("idle");
    return AUV_OK;
}

void vehicle_camera(mission *m, const char *camera, int mode)
{
    auv_camera_cmd_t c = {.utime = m->event_utime, .camera = (char *)camera, .mode = (int8_t)mode, .rate = 0, .save = 0};
    auv_camera_cmd_t_publish(m->out, "CAMERA_CMD", &c);
    bool on = mode != AUV_CAMERA_CMD_T_MODE_OFF;
    if (!strcmp(camera, "front")) {
        m->front_on = on;
        m->front_mode = mode;
    } else {
        m->down_on = on;
        m->down_mode = mode;
    }
    auv_log_event("%s camera %s", camera, on ? (mode == AUV_CAMERA_CMD_T_MODE_GREY ? "on (grey)" : "on (colour)") : "off");
}

static int camera_mode(auv_vm *vm, const char *fn, auv_value v, int *mode)
{
    double d = 0;
    int rc = want_real(vm, fn, 0, v, &d);
    if (rc) return rc;
    /* The original's startFrontCamera(1) asks for colour; 2 is grey; 0 is off. */
    if (d != 0 && d != 1 && d != 2) return auv_vm_raise(vm, "%s: mode %g: expected 1 (colour) or 2 (grey)", fn, d);
    *mode = (int)d;
    return AUV_OK;
}

static int bi_start_front(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    int mode = 0, rc = camera_mode(vm, "startFrontCamera", argv[0], &mode);
    if (!rc) vehicle_camera(M(ud), "front", mode);
    return rc;
}

static int bi_start_down(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    int mode = 0, rc = camera_mode(vm, "startDownCamera", argv[0], &mode);
    if (!rc) vehicle_camera(M(ud), "down", mode);
    return rc;
}

static int bi_stop_front(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv; (void)ret;
    vehicle_camera(M(ud), "front", AUV_CAMERA_CMD_T_MODE_OFF);
    return AUV_OK;
}

static int bi_stop_down(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv; (void)ret;
    vehicle_camera(M(ud), "down", AUV_CAMERA_CMD_T_MODE_OFF);
    return AUV_OK;
}

void vehicle_stop_cameras(mission *m)
{
    if (m->front_on) vehicle_camera(m, "front", AUV_CAMERA_CMD_T_MODE_OFF);
    if (m->down_on) vehicle_camera(m, "down", AUV_CAMERA_CMD_T_MODE_OFF);
}

void vehicle_drop(mission *m)
{
    auv_dropper_t d = {.utime = m->event_utime, .sequence = ++m->out_seq, .markers_left = 0, .accepted = 0, .reason = (char *)""};
    auv_dropper_t_publish(m->out, "DROPPER", &d);
    auv_log_event("drop requested at [%g, %g, %g]", m->robot.position[0], m->robot.position[1], m->robot.position[2]);
}

static int bi_drop(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv;
    vehicle_drop(M(ud));
    *ret = auv_real(1);
    return AUV_OK;
}

static int bi_now(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv;
    *ret = auv_real(events_elapsed_s(M(ud)));
    return AUV_OK;
}

static int bi_leave(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv; (void)ret;
    vehicle_leave(M(ud), "done");
    return AUV_OK;
}

static int bi_leave_why(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    size_t len;
    const char *why = auv_value_string(argv[0], &len);
    if (!why) return auv_vm_raise(vm, "leave: the reason must be a string, not %s", auv_vm_type_name(vm, argv[0]));
    char reason[200];
    snprintf(reason, sizeof reason, "%.*s", (int)(len < sizeof reason ? len : sizeof reason - 1), why);
    vehicle_leave(M(ud), reason);
    return AUV_OK;
}

void vehicle_leave(mission *m, const char *reason)
{
    if (!m->leave_requested) {
        m->leave_requested = true;
        snprintf(m->leave_reason, sizeof m->leave_reason, "%s", reason);
    }
}

static int bi_queue_behavior(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    mission *m = M(ud);
    if (argv[0].type != AUV_OBJECT)
        return auv_vm_raise(vm, "queueBehavior: expected a behavior object, not %s", auv_vm_type_name(vm, argv[0]));
    if (m->queue_len == MAX_QUEUE) return auv_vm_raise(vm, "queueBehavior: the queue is full (%d behaviors)", MAX_QUEUE);
    auv_handle *h = auv_vm_hold(vm, argv[0]);
    if (!h) return auv_vm_raise(vm, "queueBehavior: out of memory");
    m->queue[(m->queue_head + m->queue_len++) % MAX_QUEUE] = h;
    char name[160];
    auv_vm_format(vm, argv[0], name, sizeof name);
    auv_log_event("queued %s", name);
    return AUV_OK;
}

static int bi_mission_time_limit(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    double s = 0;
    int rc = want_real(vm, "missionTimeLimit", 0, argv[0], &s);
    if (rc) return rc;
    if (!(s > 0) || !isfinite(s)) return auv_vm_raise(vm, "missionTimeLimit: %g is not a positive number of seconds", s);
    M(ud)->time_limit_s = s;
    auv_log_event("mission time limit %g s", s);
    return AUV_OK;
}

/* ---------------------------------------------------------------- the vehicle's status */

static int string_value(auv_vm *vm, const char *text, auv_value *ret)
{
    if (auv_vm_string(vm, text, strlen(text), ret)) return auv_vm_raise(vm, "out of memory");
    return AUV_OK;
}

static int bi_arming_state(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)argv;
    mission *m = M(ud);
    return string_value(vm, m->arming_state < 0 ? "unknown" : auv_arming_state_name(m->arming_state), ret);
}

static int bi_arming_reason(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)argv;
    return string_value(vm, M(ud)->arming_reason, ret);
}

static int bi_markers_left(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm; (void)self; (void)argc; (void)argv;
    mission *m = M(ud);
    *ret = m->have_dropper ? auv_real(m->markers_left) : auv_null();
    return AUV_OK;
}

static int bi_last_drop(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)argv;
    return string_value(vm, M(ud)->last_drop, ret);
}

/* The device's entry in the health table, or NULL (with an error raised when the name is no string). */
static int device_named(auv_vm *vm, mission *m, const char *fn, auv_value name, int *index)
{
    size_t len;
    const char *s = auv_value_string(name, &len);
    if (!s) return auv_vm_raise(vm, "%s: the device's name must be a string, not %s", fn, auv_vm_type_name(vm, name));
    *index = -1;
    for (int i = 0; i < m->n_health; i++)
        if (strlen(m->health[i].name) == len && !memcmp(m->health[i].name, s, len)) *index = i;
    return AUV_OK;
}

static int bi_device_health(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc;
    mission *m = M(ud);
    int i;
    int rc = device_named(vm, m, "deviceHealth", argv[0], &i);
    if (rc) return rc;
    static const char *states[] = {"starting", "ok", "degraded", "failed", "stopping"};
    const char *h = "unknown";
    if (i >= 0) {
        int8_t st = m->health[i].state;
        h = m->event_utime - m->health[i].utime > HEALTH_SILENT_US ? "silent"
            : st >= 0 && st <= 4                                   ? states[st]
                                                                   : "unknown";
    }
    return string_value(vm, h, ret);
}

static int bi_device_status(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc;
    mission *m = M(ud);
    int i;
    int rc = device_named(vm, m, "deviceStatus", argv[0], &i);
    if (rc) return rc;
    return string_value(vm, i >= 0 ? m->health[i].status : "", ret);
}

/* A file name inside the run directory: one path component of ordinary characters. */
static bool safe_name(const char *s, size_t len)
{
    if (len == 0 || len > 200 || s[0] == '.') return false;
    for (size_t i = 0; i < len; i++) {
        char c = s[i];
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' || c == '-'))
            return false;
    }
    return true;
}

static int bi_save_image(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc;
    mission *m = M(ud);
    image_data *img = auv_native_data(argv[0], m->image_type);
    if (!img) return auv_vm_raise(vm, "saveImage: argument 1 must be an image, not %s", auv_vm_type_name(vm, argv[0]));
    size_t len;
    const char *name = auv_value_string(argv[1], &len);
    if (!name) return auv_vm_raise(vm, "saveImage: argument 2 must be a file name (string), not %s", auv_vm_type_name(vm, argv[1]));
    *ret = auv_real(0);
    if (!safe_name(name, len)) {
        auv_error("saveImage", "refused '%.*s': a name of letters, digits, '.', '_' and '-' inside the run directory is required",
                  (int)(len > 200 ? 200 : len), name);
        return AUV_OK;
    }
    if (m->replay) { /* the recorded run saved it already */
        *ret = auv_real(1);
        return AUV_OK;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/%.*s", auv_log_run_dir(), (int)len, name);
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0) {
        auv_error(path, "saveImage: %s", strerror(errno));
        return AUV_OK;
    }
    ssize_t n = write(fd, img->frame->data, (size_t)img->frame->size);
    close(fd);
    if (n != img->frame->size) {
        auv_error(path, "saveImage: %s", n < 0 ? strerror(errno) : "short write");
        return AUV_OK;
    }
    *ret = auv_real(1);
    return AUV_OK;
}

static int bi_find_bins(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc;
    mission *m = M(ud);
    image_data *img = auv_native_data(argv[0], m->image_type);
    if (!img) return auv_vm_raise(vm, "findBins: argument 1 must be an image, not %s", auv_vm_type_name(vm, argv[0]));
    /* The camera process ran the detector on this frame (vision never runs in the control loop). */
    auv_value list;
    int rc = auv_vm_list(vm, &list);
    if (rc) return rc;
    auv_handle *hold = auv_vm_hold(vm, list);
    for (int i = 0; i < img->frame->n_detections; i++) {
        const auv_detection_t *d = &img->frame->detections[i];
        if (strcmp(d->kind, "bin") != 0) continue;
        auv_value b;
        void *data;
        if ((rc = auv_vm_new_native(vm, m->bin_type, &b, &data))) break;
        memcpy(&((bin_data *)data)->d, d, sizeof *d);
        ((bin_data *)data)->d.kind = NULL; /* not owned: never read again */
        if ((rc = auv_vm_list_add(vm, list, b))) break;
    }
    *ret = auv_handle_value(hold);
    auv_vm_release(vm, hold);
    return rc;
}

/* ---------------------------------------------------------------- native types */

static int get_vec(auv_value *out, const double v[3])
{
    *out = auv_vector(v[0], v[1], v[2]);
    return AUV_OK;
}

#define ROBOT_VEC(name, field) \
    static int robot_##name(auv_vm *vm, void *d, auv_value *out) { (void)vm; return get_vec(out, ((robot_data *)d)->s.field); }
#define ROBOT_REAL(name, expr) \
    static int robot_##name(auv_vm *vm, void *d, auv_value *out) { (void)vm; const auv_vehicle_state_t *s = &((robot_data *)d)->s; *out = auv_real(expr); return AUV_OK; }
ROBOT_VEC(position, position)
ROBOT_VEC(velocity, velocity)
ROBOT_REAL(heading, s->heading)
ROBOT_REAL(angular_velocity, s->angular_velocity)
ROBOT_REAL(depth, s->depth)
ROBOT_REAL(altitude, s->altitude)
ROBOT_REAL(altitude_velocity, s->altitude_rate)
ROBOT_REAL(valid, s->position_valid && s->heading_valid && s->depth_valid)

static void free_image(void *d) { auv_frame_event_t_destroy(((image_data *)d)->frame); }
static void free_ping(void *d) { auv_ping_t_destroy(((ping_data *)d)->ping); }

static int image_width(auv_vm *vm, void *d, auv_value *out) { (void)vm; *out = auv_real(((image_data *)d)->frame->width); return AUV_OK; }
static int image_height(auv_vm *vm, void *d, auv_value *out) { (void)vm; *out = auv_real(((image_data *)d)->frame->height); return AUV_OK; }
static int image_camera(auv_vm *vm, void *d, auv_value *out)
{
    const char *c = ((image_data *)d)->frame->camera;
    return auv_vm_string(vm, c, strlen(c), out);
}

static int ping_direction(auv_vm *vm, void *d, auv_value *out) { (void)vm; return get_vec(out, ((ping_data *)d)->ping->direction_vehicle); }
static int ping_world_direction(auv_vm *vm, void *d, auv_value *out) { (void)vm; return get_vec(out, ((ping_data *)d)->ping->direction_world); }
static int ping_bearing(auv_vm *vm, void *d, auv_value *out) { (void)vm; *out = auv_real(((ping_data *)d)->ping->bearing); return AUV_OK; }
static int ping_elevation(auv_vm *vm, void *d, auv_value *out) { (void)vm; *out = auv_real(((ping_data *)d)->ping->elevation); return AUV_OK; }
static int ping_world_bearing(auv_vm *vm, void *d, auv_value *out) { (void)vm; *out = auv_real(((ping_data *)d)->ping->world_bearing); return AUV_OK; }

static int bin_position(auv_vm *vm, void *d, auv_value *out)
{
    (void)vm;
    const auv_detection_t *b = &((bin_data *)d)->d;
    if (!b->has_position) { *out = auv_null(); return AUV_OK; }
    return get_vec(out, b->position_world);
}
static int bin_relative(auv_vm *vm, void *d, auv_value *out)
{
    (void)vm;
    const auv_detection_t *b = &((bin_data *)d)->d;
    if (!b->has_position) { *out = auv_null(); return AUV_OK; }
    return get_vec(out, b->position_vehicle);
}
static int bin_center(auv_vm *vm, void *d, auv_value *out)
{
    (void)vm;
    const auv_detection_t *b = &((bin_data *)d)->d;
    *out = auv_vector(b->center_px[0], b->center_px[1], 0);
    return AUV_OK;
}
static int bin_angle(auv_vm *vm, void *d, auv_value *out) { (void)vm; *out = auv_real(((bin_data *)d)->d.angle); return AUV_OK; }
static int bin_score(auv_vm *vm, void *d, auv_value *out) { (void)vm; *out = auv_real(((bin_data *)d)->d.score); return AUV_OK; }

auv_value vehicle_robot(mission *m)
{
    auv_value v;
    void *data;
    if (auv_vm_new_native(m->vm, m->robot_type, &v, &data)) return auv_null();
    ((robot_data *)data)->s = m->robot;
    return v;
}

auv_value vehicle_image(mission *m, const auv_frame_event_t *frame)
{
    auv_value v;
    void *data;
    /* The frame's copy is counted in the VM's heap: a frame is some 50 kB against a
     * native's hundred bytes, and uncounted they piled up between collections. */
    size_t held = (size_t)auv_frame_event_t_encoded_size(frame);
    if (auv_vm_new_native_holding(m->vm, m->image_type, held, &v, &data)) return auv_null();
    ((image_data *)data)->frame = auv_frame_event_t_copy(frame);
    return v;
}

const auv_frame_event_t *vehicle_frame_of(mission *m, auv_value image)
{
    image_data *img = auv_native_data(image, m->image_type);
    return img ? img->frame : NULL;
}

auv_value vehicle_ping(mission *m, const auv_ping_t *ping)
{
    auv_value v;
    void *data;
    if (auv_vm_new_native_holding(m->vm, m->ping_type, (size_t)auv_ping_t_encoded_size(ping), &v, &data))
        return auv_null();
    ((ping_data *)data)->ping = auv_ping_t_copy(ping);
    return v;
}

static void script_print(void *ud, const char *text, size_t len)
{
    mission *m = ud;
    fwrite(text, 1, len, stdout);
    fflush(stdout);
    /* One log line and one event per print, without its trailing newline. */
    size_t n = len;
    while (n && (text[n - 1] == '\n' || text[n - 1] == '\r')) n--;
    if (!n) return;
    char *line = malloc(n + 1);
    if (!line) return;
    memcpy(line, text, n);
    line[n] = 0;
    auv_info("print: %s", line);
    events_emit(m, "print", m->active_name, line, 0);
    free(line);
}

int vehicle_register(mission *m)
{
    auv_vm *vm = m->vm;
    struct { const char *name; int arity; auv_native_fn fn; } fns[] = {
        {"now", 0, bi_now},
        {"leave", 0, bi_leave},
        {"leave", 1, bi_leave_why},
        {"queueBehavior", 1, bi_queue_behavior},
        {"setWaypoint", 2, bi_set_waypoint},
        {"holdDepth", 2, bi_hold_depth},
        {"setVelocity", 3, bi_set_velocity},
        {"surface", 0, bi_surface},
        {"idle", 0, bi_idle},
        {"startFrontCamera", 1, bi_start_front},
        {"stopFrontCamera", 0, bi_stop_front},
        {"startDownCamera", 1, bi_start_down},
        {"stopDownCamera", 0, bi_stop_down},
        {"drop", 0, bi_drop},
        {"findBins", 1, bi_find_bins},
        {"saveImage", 2, bi_save_image},
        {"missionTimeLimit", 1, bi_mission_time_limit},
        {"armingState", 0, bi_arming_state},
        {"armingReason", 0, bi_arming_reason},
        {"markersLeft", 0, bi_markers_left},
        {"lastDrop", 0, bi_last_drop},
        {"deviceHealth", 1, bi_device_health},
        {"deviceStatus", 1, bi_device_status},
    };
    for (size_t i = 0; i < sizeof fns / sizeof fns[0]; i++)
        if (auv_vm_register_function(vm, fns[i].name, fns[i].arity, fns[i].fn, m)) return -1;

    m->robot_type = auv_vm_register_type(vm, "Robot", sizeof(robot_data), NULL);
    m->image_type = auv_vm_register_type(vm, "Image", sizeof(image_data), free_image);
    m->ping_type = auv_vm_register_type(vm, "Ping", sizeof(ping_data), free_ping);
    m->bin_type = auv_vm_register_type(vm, "Bin", sizeof(bin_data), NULL);
    if (!m->robot_type || !m->image_type || !m->ping_type || !m->bin_type) return -1;
    auv_type_member(m->robot_type, "position", robot_position, NULL);
    auv_type_member(m->robot_type, "velocity", robot_velocity, NULL);
    auv_type_member(m->robot_type, "heading", robot_heading, NULL);
    auv_type_member(m->robot_type, "angularVelocity", robot_angular_velocity, NULL);
    auv_type_member(m->robot_type, "depth", robot_depth, NULL);
    auv_type_member(m->robot_type, "altitude", robot_altitude, NULL);
    auv_type_member(m->robot_type, "altitudeVelocity", robot_altitude_velocity, NULL);
    auv_type_member(m->robot_type, "valid", robot_valid, NULL);
    auv_type_member(m->image_type, "width", image_width, NULL);
    auv_type_member(m->image_type, "height", image_height, NULL);
    auv_type_member(m->image_type, "camera", image_camera, NULL);
    auv_type_member(m->ping_type, "direction", ping_direction, NULL);
    auv_type_member(m->ping_type, "worldDirection", ping_world_direction, NULL);
    auv_type_member(m->ping_type, "bearing", ping_bearing, NULL);
    auv_type_member(m->ping_type, "elevation", ping_elevation, NULL);
    auv_type_member(m->ping_type, "worldBearing", ping_world_bearing, NULL);
    auv_type_member(m->bin_type, "position", bin_position, NULL);
    auv_type_member(m->bin_type, "relative", bin_relative, NULL);
    auv_type_member(m->bin_type, "center", bin_center, NULL);
    auv_type_member(m->bin_type, "angle", bin_angle, NULL);
    auv_type_member(m->bin_type, "score", bin_score, NULL);
    return 0;
}

auv_print_fn vehicle_print_fn(void) { return script_print; }
