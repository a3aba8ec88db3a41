/* Behaviors written in C, queued from scripts like any other:
 *     queueBehavior(new HoldDepth(1.0, 20));
 * Each is a table entry below: a constructor from the script's arguments, and
 * handlers that receive the same events and call the same vehicle commands as the
 * built-ins. To let scripts write `new Name(...)`, each gets a small script class
 * (made from the table when the process starts) whose methods forward every event
 * to nativeEvent(); that class is the only script involved.
 *
 * Adding one: write its state struct, a make() that reads the arguments, the
 * handlers it needs, and a row in NATIVE_BEHAVIORS (docs/behaviors.md). */
#include "behavior.h"

#include "log/log.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef enum { EV_ENTER, EV_THINK, EV_LEAVE, EV_FRAME, EV_PING } event_kind;

typedef struct native_def {
    const char *name;
    int arity;
    size_t size;
    /* reads the constructor's arguments into state; raises on bad ones */
    int (*make)(auv_vm *vm, void *state, const auv_value *args);
    void (*on_event)(mission *m, void *state, event_kind ev, double t, const auv_value *extra);
    void (*describe)(const void *state, char *buf, size_t len);
} native_def;

typedef struct {
    const native_def *def;
    double state[16]; /* room for any behavior's state below */
} native_instance;

static double wrap(double a)
{
    while (a > M_PI) a -= 2 * M_PI;
    while (a <= -M_PI) a += 2 * M_PI;
    return a;
}

static int arg_real(auv_vm *vm, const char *who, const auv_value *args, int i, double *out)
{
    if (args[i].type != AUV_REAL)
        return auv_vm_raise(vm, "new %s: argument %d must be a real, not %s", who, i + 1, auv_vm_type_name(vm, args[i]));
    *out = args[i].u.n;
    return AUV_OK;
}

/* ---- HoldDepth(depth, seconds): dive or rise to a depth, hold it and the heading for a while. */
typedef struct { double depth, seconds, start, heading; } hold_depth;

static int hold_make(auv_vm *vm, void *s, const auv_value *a)
{
    hold_depth *h = s;
    int rc;
    if ((rc = arg_real(vm, "HoldDepth", a, 0, &h->depth)) || (rc = arg_real(vm, "HoldDepth", a, 1, &h->seconds))) return rc;
    if (h->depth < 0) return auv_vm_raise(vm, "new HoldDepth: depth %g must be 0 or more (metres below the surface)", h->depth);
    return AUV_OK;
}

static void hold_event(mission *m, void *s, event_kind ev, double t, const auv_value *extra)
{
    (void)extra;
    hold_depth *h = s;
    if (ev == EV_ENTER) {
        h->start = t;
        h->heading = m->robot.heading;
        vehicle_hold_depth(m, h->depth, h->heading);
    } else if (ev == EV_THINK && t - h->start >= h->seconds) {
        vehicle_leave(m, fabs(m->robot.depth - h->depth) < 0.2 ? "done" : "timed out off depth");
    }
}

static void hold_describe(const void *s, char *buf, size_t len)
{
    const hold_depth *h = s;
    snprintf(buf, len, "HoldDepth[%g,%g]", h->depth, h->seconds);
}

/* ---- GoTo(position, heading, seconds): the waypoint behavior, compiled. */
typedef struct { double target[3], heading, seconds, start; } go_to;

static int goto_make(auv_vm *vm, void *s, const auv_value *a)
{
    go_to *g = s;
    if (a[0].type != AUV_VECTOR) return auv_vm_raise(vm, "new GoTo: argument 1 must be a vector, not %s", auv_vm_type_name(vm, a[0]));
    g->target[0] = a[0].u.n;
    g->target[1] = a[0].y;
    g->target[2] = a[0].z;
    int rc;
    if ((rc = arg_real(vm, "GoTo", a, 1, &g->heading)) || (rc = arg_real(vm, "GoTo", a, 2, &g->seconds))) return rc;
    return AUV_OK;
}

static void goto_event(mission *m, void *s, event_kind ev, double t, const auv_value *extra)
{
    (void)extra;
    go_to *g = s;
    if (ev == EV_ENTER) {
        g->start = t;
        vehicle_set_waypoint(m, g->target, g->heading);
    } else if (ev == EV_THINK) {
        double dx = g->target[0] - m->robot.position[0], dy = g->target[1] - m->robot.position[1],
               dz = g->target[2] - m->robot.position[2];
        if (sqrt(dx * dx + dy * dy + dz * dz) < 0.2 && fabs(wrap(g->heading - m->robot.heading)) < M_PI / 36)
            vehicle_leave(m, "done");
        else if (t - g->start > g->seconds)
            vehicle_leave(m, "timed out");
    }
}

static void goto_describe(const void *s, char *buf, size_t len)
{
    const go_to *g = s;
    snprintf(buf, len, "GoTo[[%g, %g, %g],%g]", g->target[0], g->target[1], g->target[2], g->heading);
}

/* ---- DropOnBin(seconds): with the down camera, centre over the nearest bin the
 * camera process reports, drop a marker on it, and leave.
 * A detection near the image's edge places the bin worst (the camera's model is least
 * true there, and the bin may be cut off): the vehicle goes only halfway toward it, and
 * nearer the bin comes to the middle of the view and is placed better. A bin lost from
 * view for RECENTRE_AFTER_S (the estimate was off and the vehicle went past it, or the
 * water carried it away) is looked for again: over its last estimate, then (still not in
 * view after as long again) from where the vehicle last saw it, and so on by turns. */
#define EDGE_SHARE 0.3      /* a detection's centre farther than this share of the image from its middle */
#define RECENTRE_AFTER_S 3.0
typedef struct {
    double seconds, start, centred_since, dropped, depth;
    double seen_t, seen_at[2]; /* when a bin was last seen, and where the vehicle was then */
    double bin_at[2];          /* the last estimate of the bin */
    double recentred_t;        /* when the last re-centring began (< 0: none since the bin was seen) */
    double recentres;
} drop_on_bin;

static int drop_make(auv_vm *vm, void *s, const auv_value *a)
{
    return arg_real(vm, "DropOnBin", a, 0, &((drop_on_bin *)s)->seconds);
}

/* The bin to centre over: the best scored at first, then the one nearest the last estimate,
 * so that two bins in view (they stand 1.5 m apart) do not take turns (measured: a kind
 * world's DropOnBin swung between two for its 90 s). */
static const auv_detection_t *best_bin(const drop_on_bin *d, const auv_frame_event_t *f)
{
    const auv_detection_t *best = NULL;
    double best_d = INFINITY;
    for (int i = 0; f && i < f->n_detections; i++) {
        const auv_detection_t *b = &f->detections[i];
        if (strcmp(b->kind, "bin") || !b->has_position) continue;
        if (d->seen_t >= 0) {
            double dist = hypot(b->position_world[0] - d->bin_at[0], b->position_world[1] - d->bin_at[1]);
            if (dist < best_d) {
                best_d = dist;
                best = b;
            }
        } else if (!best || b->score > best->score) {
            best = b;
        }
    }
    return best;
}

static void drop_on_frame(mission *m, drop_on_bin *d, double t, const auv_frame_event_t *f)
{
    const auv_detection_t *best = best_bin(d, f);
    if (!best) return;
    const double *pos = best->position_world, *at = m->robot.position;
    d->seen_t = t;
    d->seen_at[0] = at[0];
    d->seen_at[1] = at[1];
    d->bin_at[0] = pos[0];
    d->bin_at[1] = pos[1];
    d->recentred_t = -1;
    double dx = pos[0] - at[0], dy = pos[1] - at[1];
    bool edge = f->width > 0 && f->height > 0 &&
                (fabs(best->center_px[0] / f->width - 0.5) > EDGE_SHARE || fabs(best->center_px[1] / f->height - 0.5) > EDGE_SHARE);
    double share = edge ? 0.5 : 1;
    double target[3] = {at[0] + share * dx, at[1] + share * dy, -d->depth};
    vehicle_set_waypoint(m, target, m->robot.heading);
    if (!edge && sqrt(dx * dx + dy * dy) < 0.1) {
        if (d->centred_since < 0) d->centred_since = t;
        if (t - d->centred_since > 1.0) {
            vehicle_drop(m);
            d->dropped = 1;
            char why[80];
            if (d->recentres > 0)
                snprintf(why, sizeof why, "done: dropped on a bin (re-centred %g times)", d->recentres);
            else
                snprintf(why, sizeof why, "done: dropped on a bin");
            vehicle_leave(m, why);
        }
    } else {
        d->centred_since = -1;
    }
}

static void drop_event(mission *m, void *s, event_kind ev, double t, const auv_value *extra)
{
    drop_on_bin *d = s;
    if (ev == EV_ENTER) {
        d->start = t;
        d->centred_since = -1;
        d->seen_t = -1;
        d->recentred_t = -1;
        d->depth = m->robot.depth;
        vehicle_camera(m, "down", 1);
    } else if (ev == EV_FRAME && !d->dropped) {
        drop_on_frame(m, d, t, vehicle_frame_of(m, extra[1]));
    } else if (ev == EV_THINK && t - d->start > d->seconds) {
        vehicle_leave(m, "timed out: no bin centred");
    } else if (ev == EV_THINK && !d->dropped && d->seen_t >= 0 &&
               t - (d->recentred_t >= 0 ? d->recentred_t : d->seen_t) > RECENTRE_AFTER_S) {
        bool over_it = d->recentred_t < 0 || (int)d->recentres % 2 == 0;
        const double *where = over_it ? d->bin_at : d->seen_at;
        double back[3] = {where[0], where[1], -d->depth};
        vehicle_set_waypoint(m, back, m->robot.heading);
        d->recentred_t = t;
        d->recentres++;
        d->centred_since = -1;
        char text[96];
        snprintf(text, sizeof text, "bin out of view: to [%.2f, %.2f], %s", back[0], back[1],
                 over_it ? "its last estimate" : "where it was seen from");
        auv_info("DropOnBin: %s", text);
        events_emit(m, "print", m->active_name, text, 0);
    }
}

static void drop_describe(const void *s, char *buf, size_t len)
{
    snprintf(buf, len, "DropOnBin[%g]", ((const drop_on_bin *)s)->seconds);
}

static const native_def NATIVE_BEHAVIORS[] = {
    {"HoldDepth", 2, sizeof(hold_depth), hold_make, hold_event, hold_describe},
    {"GoTo", 3, sizeof(go_to), goto_make, goto_event, goto_describe},
    {"DropOnBin", 1, sizeof(drop_on_bin), drop_make, drop_event, drop_describe},
};
#define N_NATIVE (sizeof NATIVE_BEHAVIORS / sizeof NATIVE_BEHAVIORS[0])

_Static_assert(sizeof(hold_depth) <= sizeof(((native_instance *)0)->state), "state too large");
_Static_assert(sizeof(go_to) <= sizeof(((native_instance *)0)->state), "state too large");
_Static_assert(sizeof(drop_on_bin) <= sizeof(((native_instance *)0)->state), "state too large");

/* nativeBehavior(name, {args}) -> the C state behind a compiled behavior */
static int nb_make(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc;
    mission *m = ud;
    size_t len;
    const char *name = auv_value_string(argv[0], &len);
    for (size_t i = 0; name && i < N_NATIVE; i++) {
        const native_def *def = &NATIVE_BEHAVIORS[i];
        if (strlen(def->name) != len || memcmp(def->name, name, len)) continue;
        if (auv_list_size(argv[1]) != (size_t)def->arity)
            return auv_vm_raise(vm, "new %s takes %d arguments", def->name, def->arity);
        auv_value args[8];
        for (int k = 0; k < def->arity; k++) args[k] = auv_list_get(argv[1], (size_t)k);
        void *data;
        int rc = auv_vm_new_native(vm, m->compiled_type, ret, &data);
        if (rc) return rc;
        native_instance *ni = data;
        ni->def = def;
        return def->make(vm, ni->state, args);
    }
    return auv_vm_raise(vm, "nativeBehavior: no compiled behavior named '%.*s'", (int)len, name ? name : "");
}

/* nativeEvent(state, kind, robot, t, a, b) */
static int nb_event(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc; (void)ret;
    mission *m = ud;
    native_instance *ni = auv_native_data(argv[0], m->compiled_type);
    if (!ni) return auv_vm_raise(vm, "nativeEvent: not a compiled behavior");
    static const char *kinds[] = {"enter", "think", "leave", "frame", "ping"};
    size_t len;
    const char *k = auv_value_string(argv[1], &len);
    for (int e = 0; k && e < 5; e++) {
        if (strlen(kinds[e]) == len && !memcmp(kinds[e], k, len)) {
            ni->def->on_event(m, ni->state, (event_kind)e, argv[3].u.n, &argv[4]);
            return AUV_OK;
        }
    }
    return auv_vm_raise(vm, "nativeEvent: unknown event");
}

static int nb_string(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self; (void)argc;
    mission *m = ud;
    native_instance *ni = auv_native_data(argv[0], m->compiled_type);
    char buf[160];
    if (ni) ni->def->describe(ni->state, buf, sizeof buf);
    else snprintf(buf, sizeof buf, "?");
    return auv_vm_string(vm, buf, strlen(buf), ret);
}

int native_behaviors_register(mission *m)
{
    /* The compiled behaviors' state is a native type of its own. */
    m->compiled_type = auv_vm_register_type(m->vm, "CompiledBehavior", sizeof(native_instance), NULL);
    if (!m->compiled_type) return -1;
    auv_vm_register_function(m->vm, "nativeBehavior", 2, nb_make, m);
    auv_vm_register_function(m->vm, "nativeEvent", 6, nb_event, m);
    auv_vm_register_function(m->vm, "nativeString", 1, nb_string, m);
    char src[8192];
    size_t n = 0;
    for (size_t i = 0; i < N_NATIVE; i++) {
        const native_def *d = &NATIVE_BEHAVIORS[i];
        char params[64] = "", list[64] = "";
        for (int k = 0; k < d->arity; k++) {
            char one[16];
            snprintf(one, sizeof one, "%sa%d", k ? ", " : "", k);
            strcat(params, one);
            strcat(list, one);
        }
        n += (size_t)snprintf(src + n, sizeof src - n,
                              "behavior %s {\n  var native_;\n"
                              "  method %s(%s) { native_ = nativeBehavior(\"%s\", {%s}); }\n"
                              "  method onEnter(robot, t) { nativeEvent(native_, \"enter\", robot, t, null, null); }\n"
                              "  method onThink(robot, t) { nativeEvent(native_, \"think\", robot, t, null, null); }\n"
                              "  method onLeave(robot, t) { nativeEvent(native_, \"leave\", robot, t, null, null); }\n"
                              "  method onFrame(robot, t, camera, image) { nativeEvent(native_, \"frame\", robot, t, camera, image); }\n"
                              "  method onPing(robot, t, ping) { nativeEvent(native_, \"ping\", robot, t, ping, null); }\n"
                              "  method toString() { return nativeString(native_); }\n}\n",
                              d->name, d->name, params, d->name, list);
    }
    if (auv_vm_load_string(m->vm, "(compiled behaviors)", src) != AUV_OK) {
        auv_error("behavior", "compiled behaviors: %s", auv_vm_error(m->vm));
        return -1;
    }
    return 0;
}
