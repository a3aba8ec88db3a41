/* Failsafes of the propulsion process: see guard.h. */
#include "guard.h"

#include "clock/clock.h"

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

static guard_verdict verdict(guard *g, int64_t now, bool need_source, char *why, unsigned len);

guard_verdict guard_check(guard *g, int64_t now, bool need_source, char *why, unsigned len)
{
    g->cause = GUARD_OK;
    return verdict(g, now, need_source, why, len);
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
