/* The propulsion process's failsafes, as one decision made at every
 * computation: whether the thrusters may follow the controller, and if not,
 * why (the reason published in THRUST and logged when it changes).
 *   - no state yet (for first_state_timeout after start that is the normal
 *     wait for the navigation to come up, logged as an event; after it, a
 *     failsafe like the others), the last state older than state_timeout (by its utime or
 *     by when it came, whichever is older), or one that says the position,
 *     heading or depth is not known (the law would steer by it);
 *   - the waypoint's source has stopped: its heartbeat said "stopping" or
 *     "failed", or none came for heartbeat_timeout (a crash says nothing);
 *   - deeper than max_depth: the vehicle surfaces (latched until a new
 *     request arrives with the vehicle back above max_depth);
 *   - with the arming state required (devices.arming on): no ARMING heard for
 *     arming_timeout, or a state other than running, is zero thrust; aborted is
 *     surfacing (propulsion drives it, whatever the behavior does).
 * All times are clock microseconds. */
#ifndef AUV_PROPULSION_GUARD_H
#define AUV_PROPULSION_GUARD_H

#include <stdbool.h>
#include <stdint.h>

typedef enum { GUARD_FOLLOW = 0, GUARD_ZERO = 1, GUARD_SURFACE = 2 } guard_verdict;
/* Why, as a value that stays the same while the cause does (the text carries ages). */
typedef enum {
    GUARD_OK = 0,
    GUARD_AWAIT_STATE,        /* no state yet, within first_state_timeout of start: not a fault */
    GUARD_NO_STATE,
    GUARD_STALE_STATE,
    GUARD_UNKNOWN_STATE,
    GUARD_TOO_DEEP,
    GUARD_SOURCE_STOPPED,
    GUARD_SOURCE_LOST,
    GUARD_AWAIT_ARMING,       /* no ARMING yet, within first_state_timeout of start: not a fault */
    GUARD_NO_ARMING,          /* none heard for arming_timeout: not running, as far as we know */
    GUARD_NOT_ARMED,          /* heard, and not running: disarmed, armed, countdown, ended, killed */
    GUARD_ABORTED,            /* aborted: surfacing */
} guard_cause;

typedef struct guard {
    int64_t state_timeout, heartbeat_timeout;
    double max_depth;
    int64_t started, first_state_timeout; /* the wait for a first state (guard_expect_state) */

    bool have_state;
    int64_t state_time;       /* the last state's utime */
    int64_t state_received;   /* when it came (a utime from the future must not keep it fresh) */
    double depth;             /* its depth, metres */
    bool state_known;         /* its position, heading and depth are valid */

    char source[64];          /* the current request's source ("" none) */
    int64_t source_since;     /* when that request came: grace for a first heartbeat */
    int64_t source_heard;     /* the source's last heartbeat, 0 none */
    bool source_stopped;      /* its last heartbeat said stopping or failed */

    bool surfacing;           /* max_depth tripped */

    bool require_arming;      /* guard_require_arming was called */
    int64_t arming_timeout;
    int64_t arming_heard;     /* when the last ARMING came, 0 none */
    int arming_state;         /* its state (arming_t's constants) */
    guard_cause cause;        /* of the last guard_check */
} guard;



void guard_init(guard *g, int64_t state_timeout, int64_t heartbeat_timeout, double max_depth);
/* The first state is awaited from `now` for `within` us: until then its absence is the
 * normal start-up (GUARD_AWAIT_STATE), after it a fault (GUARD_NO_STATE). Without this
 * call, no state is a fault at once. */
void guard_expect_state(guard *g, int64_t now, int64_t within);
/* A state with its utime, received at now; known: its position, heading and
 * depth are valid and finite. */
void guard_state(guard *g, int64_t utime, int64_t now, double depth, bool known);
/* A new request from `source`; clears a surfacing latch once back above max_depth. */
void guard_request(guard *g, const char *source, int64_t now);
/* A heartbeat (heartbeat_t STATE_ value in `state`). */
void guard_heartbeat(guard *g, const char *name, int8_t state, int64_t now);
/* The thrusters follow only the arming state's running (and surface on aborted); an
 * ARMING older than timeout counts as none. */
void guard_require_arming(guard *g, int64_t timeout);
void guard_arming(guard *g, int state, int64_t now);
/* The verdict now, the reason in why when it is not GUARD_FOLLOW. */
guard_verdict guard_check(guard *g, int64_t now, bool need_source, char *why, unsigned len);

#endif
