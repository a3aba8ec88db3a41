/* The arming state machine: see safety.h and docs/running.md, "Arming". One
 * transition per call, so that the caller logs and publishes each. */
#include "safety/safety.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

const char *auv_arming_state_name(int state)
{
    static const char *names[] = {"disarmed", "armed", "countdown", "running", "ended", "aborted", "killed"};
    return state >= 0 && state < (int)(sizeof names / sizeof names[0]) ? names[state] : "unknown";
}

bool auv_arming_may_drive(int state) { return state == AUV_ARMING_RUNNING || state == AUV_ARMING_ABORTED; }

void auv_arming_init(auv_arming *a, const auv_safety_config *cfg, int64_t now)
{
    memset(a, 0, sizeof *a);
    a->cfg = *cfg;
    a->state = AUV_ARMING_DISARMED;
    a->since = now;
    a->inputs.battery_voltage = NAN;
    snprintf(a->reason, sizeof a->reason, "starting: no reading of the inputs yet");
}

static int enter(auv_arming *a, int state, int64_t now, const char *fmt, ...) __attribute__((format(printf, 4, 5)));

static int enter(auv_arming *a, int state, int64_t now, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(a->reason, sizeof a->reason, fmt, ap);
    va_end(ap);
    a->state = state;
    a->since = now;
    a->transitions++;
    return AUV_ARMING_CHANGED;
}

/* How long a level has held, tracking its start in *since (0: not holding). */
static bool held(int64_t *since, bool now_true, int64_t now, double hold_s)
{
    if (!now_true) {
        *since = 0;
        return false;
    }
    if (*since == 0)
        *since = now;
    return (double)(now - *since) >= hold_s * 1e6;
}

static int battery_note(auv_arming *a, double v, int64_t now)
{
    const auv_safety_config *c = &a->cfg;
    bool known = isfinite(v);
    if (known && v > c->battery_warn + 0.2)
        a->battery_warned = false; /* a fresh battery (or a recovered reading) warns again */
    if (held(&a->battery_warn_since, known && v < c->battery_warn, now, c->battery_hold) && !a->battery_warned) {
        a->battery_warned = true;
        snprintf(a->note, sizeof a->note, "battery %.2f V below the warning level %.2f V", v, c->battery_warn);
        return AUV_ARMING_NOTE;
    }
    return 0;
}

int auv_arming_update(auv_arming *a, const auv_safety_inputs *in, int64_t now)
{
    const auv_safety_config *c = &a->cfg;
    a->inputs = *in;
    if (!in->known) {
        /* Not read: the state holds (the dac process's interlock and propulsion's own
         * timeouts cover a module that is gone); nothing arms on an unknown switch. */
        a->battery_warn_since = a->battery_low_since = 0;
        return 0;
    }
    double v = in->battery_voltage;
    int done = battery_note(a, v, now);
    bool battery_low = held(&a->battery_low_since, isfinite(v) && v < c->battery_surface, now, c->battery_hold);
    int s = a->state;
    if (in->kill_pulled) {
        if (s == AUV_ARMING_COUNTDOWN || s == AUV_ARMING_RUNNING)
            return done | enter(a, AUV_ARMING_KILLED, now, "kill switch pulled: the mission ends%s",
                                c->restart_on_rearm ? " (re-arming restarts it from the start)" : "");
        if (s == AUV_ARMING_ABORTED)
            return done | enter(a, AUV_ARMING_KILLED, now, "kill switch pulled during the abort (%s)", a->reason);
        if (s == AUV_ARMING_ARMED)
            return done | enter(a, AUV_ARMING_DISARMED, now, "kill switch pulled");
        if (s == AUV_ARMING_DISARMED && strcmp(a->reason, "kill switch pulled"))
            snprintf(a->reason, sizeof a->reason, "kill switch pulled");
        return done;
    }
    switch (s) {
    case AUV_ARMING_DISARMED:
        if (in->leak) {
            snprintf(a->reason, sizeof a->reason, "leak: the vehicle does not arm");
            return done;
        }
        if (battery_low) {
            snprintf(a->reason, sizeof a->reason, "battery %.2f V below %.2f V: the vehicle does not arm", v,
                     c->battery_surface);
            return done;
        }
        return done | enter(a, AUV_ARMING_ARMED, now, "kill switch in");
    case AUV_ARMING_KILLED:
        /* A kill during an abort is not undone by re-arming: what made the abort still holds. */
        if (c->restart_on_rearm && strncmp(a->reason, "kill switch pulled during the abort", 35))
            return done | enter(a, AUV_ARMING_ARMED, now, "re-armed after the kill: the mission restarts from the start");
        return done;
    case AUV_ARMING_ENDED:
    case AUV_ARMING_ABORTED:
        return done;
    default:
        break;
    }
    /* Armed, counting down or running. */
    if (in->leak)
        return done | enter(a, AUV_ARMING_ABORTED, now, "leak: surfacing");
    if (battery_low)
        return done | enter(a, AUV_ARMING_ABORTED, now, "battery %.2f V below the surfacing level %.2f V: surfacing",
                            v, c->battery_surface);
    if (s == AUV_ARMING_ARMED && in->mission_on)
        return done | enter(a, AUV_ARMING_COUNTDOWN, now, "mission switch on: running in %g s", c->countdown);
    if (s == AUV_ARMING_COUNTDOWN) {
        if (!in->mission_on)
            return done | enter(a, AUV_ARMING_ARMED, now, "mission switch off during the countdown");
        if ((double)(now - a->since) >= c->countdown * 1e6)
            return done | enter(a, AUV_ARMING_RUNNING, now, "countdown of %g s over: the mission runs", c->countdown);
    }
    return done;
}

int auv_arming_abort(auv_arming *a, const char *reason, int64_t now)
{
    int s = a->state;
    if (s != AUV_ARMING_ARMED && s != AUV_ARMING_COUNTDOWN && s != AUV_ARMING_RUNNING)
        return 0;
    return enter(a, AUV_ARMING_ABORTED, now, "%s: surfacing", reason);
}

int auv_arming_mission_ended(auv_arming *a, int status, const char *why, int64_t now)
{
    int s = a->state;
    if (s != AUV_ARMING_ARMED && s != AUV_ARMING_COUNTDOWN && s != AUV_ARMING_RUNNING)
        return 0;
    if (status == 0)
        return enter(a, AUV_ARMING_ENDED, now, "mission complete");
    return enter(a, AUV_ARMING_ENDED, now, "mission ended: %s (status %d)", why && why[0] ? why : "by itself", status);
}
