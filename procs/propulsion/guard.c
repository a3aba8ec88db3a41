/* Failsafes of the propulsion process: see guard.h. */
#include "guard.h"

#include "clock/clock.h"
#include "safety/safety.h"

#include <auv_heartbeat_t.h>

#include <stdio.h>
#include <string.h>

void guard_init(guard *g, int64_t state_timeout, int64_t heartbeat_timeout, double max_depth)
{
    memset(g, 0, sizeof *g);
    g->state_timeout = state_timeout;
    g->heartbeat_timeout = heartbeat_timeout;
    g->max_depth = max_depth;
}

void guard_expect_state(guard *g, int64_t now, int64_t within)
{
    g->started = now;
    g->first_state_timeout = within;
}

void guard_state(guard *g, int64_t utime, int64_t now, double depth, bool known)
{
    g->have_state = true;
    g->state_time = utime;
    g->state_received = now;
    g->depth = depth;
    g->state_known = known;
    if (known && depth > g->max_depth)
        g->surfacing = true;
}

void guard_request(guard *g, const char *source, int64_t now)
{
    if (strcmp(g->source, source) != 0) {
        snprintf(g->source, sizeof g->source, "%s", source);
        g->source_heard = 0;
        g->source_stopped = false;
        g->source_since = now;
    }
    if (g->surfacing && g->depth <= g->max_depth)
        g->surfacing = false;
}

void guard_heartbeat(guard *g, const char *name, int8_t state, int64_t now)
{
    if (!g->source[0] || strcmp(name, g->source) != 0)
        return;
    g->source_heard = now;
    g->source_stopped = state == AUV_HEARTBEAT_T_STATE_STOPPING || state == AUV_HEARTBEAT_T_STATE_FAILED;
}

void guard_require_arming(guard *g, int64_t timeout)
{
    g->require_arming = true;
    g->arming_timeout = timeout;
}

void guard_arming(guard *g, int state, int64_t now)
{
    g->arming_heard = now;
    g->arming_state = state;
}

/* GUARD_ZERO when the arming state forbids driving, GUARD_SURFACE when aborted, else GUARD_FOLLOW. */
static guard_verdict arming_verdict(guard *g, int64_t now, char *why, unsigned len)
{
    if (!g->require_arming)
        return GUARD_FOLLOW;
    if (!g->arming_heard || now - g->arming_heard > g->arming_timeout) {
        bool starting = !g->arming_heard && auv_clock_since(now, g->started) <= g->first_state_timeout;
        g->cause = starting ? GUARD_AWAIT_ARMING : GUARD_NO_ARMING;
        if (starting)
            snprintf(why, len, "waiting for the first arming state");
        else if (g->arming_heard)
            snprintf(why, len, "no arming state for %.2f s (limit %.2f s): not running", (double)(now - g->arming_heard) / 1e6,
                     (double)g->arming_timeout / 1e6);
        else
            snprintf(why, len, "no arming state heard: not running");
        return GUARD_ZERO;
    }
    if (g->arming_state == AUV_ARMING_ABORTED) {
        g->cause = GUARD_ABORTED;
        snprintf(why, len, "aborted: surfacing");
        return GUARD_SURFACE;
    }
    if (g->arming_state != AUV_ARMING_RUNNING) {
        g->cause = GUARD_NOT_ARMED;
        snprintf(why, len, "arming state %s: not running", auv_arming_state_name(g->arming_state));
        return GUARD_ZERO;
    }
    return GUARD_FOLLOW;
}

static guard_verdict verdict(guard *g, int64_t now, bool need_source, char *why, unsigned len);

guard_verdict guard_check(guard *g, int64_t now, bool need_source, char *why, unsigned len)
{
    g->cause = GUARD_OK;
    guard_verdict armed = arming_verdict(g, now, why, len);
    if (armed == GUARD_ZERO)
        return GUARD_ZERO;
    guard_cause arming_cause = g->cause;
    guard_verdict v = verdict(g, now, need_source, why, len);
    /* Aborted: surface, unless the state itself forbids driving (unknown, stale). */
    if (armed == GUARD_SURFACE && v != GUARD_ZERO) {
        g->cause = arming_cause;
        snprintf(why, len, "aborted: surfacing");
        return GUARD_SURFACE;
    }
    return v;
}

static guard_verdict verdict(guard *g, int64_t now, bool need_source, char *why, unsigned len)
{
    if (!g->have_state) {
        if (auv_clock_since(now, g->started) <= g->first_state_timeout) {
            g->cause = GUARD_AWAIT_STATE;
            snprintf(why, len, "waiting for the first vehicle state");
        } else {
            g->cause = GUARD_NO_STATE;
            snprintf(why, len, "no vehicle state yet, %.1f s after start (limit %.1f s)",
                     (double)auv_clock_since(now, g->started) / 1e6, (double)g->first_state_timeout / 1e6);
        }
        return GUARD_ZERO;
    }
    int64_t age = auv_clock_since(now, g->state_time), since_received = auv_clock_since(now, g->state_received);
    if (since_received > age)
        age = since_received;
    if (age > g->state_timeout) {
        g->cause = GUARD_STALE_STATE;
        snprintf(why, len, "stale state: the last is %.2f s old (limit %.2f s)", (double)age / 1e6,
                 (double)g->state_timeout / 1e6);
        return GUARD_ZERO;
    }
    if (!g->state_known) {
        g->cause = GUARD_UNKNOWN_STATE;
        snprintf(why, len, "the state says the position, heading or depth is not known (or is not a number)");
        return GUARD_ZERO;
    }
    if (g->surfacing) {
        g->cause = GUARD_TOO_DEEP;
        snprintf(why, len, "deeper than max_depth %.2f m: surfacing", g->max_depth);
        return GUARD_SURFACE;
    }
    if (need_source && g->source[0]) {
        if (g->source_stopped) {
            g->cause = GUARD_SOURCE_STOPPED;
            snprintf(why, len, "the waypoint's source \"%s\" has stopped", g->source);
            return GUARD_ZERO;
        }
        int64_t last = g->source_heard ? g->source_heard : g->source_since; /* both this clock's */
        if (now - last > g->heartbeat_timeout) {
            g->cause = GUARD_SOURCE_LOST;
            snprintf(why, len, "heartbeat of the waypoint's source \"%s\" lost (none for %.2f s)", g->source,
                     (double)(now - last) / 1e6);
            return GUARD_ZERO;
        }
    }
    return GUARD_FOLLOW;
}
