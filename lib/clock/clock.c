/* Process-wide clock state. The state is global on purpose: a process has one
 * notion of time, and every module must agree on it without passing a handle. */
#include "clock/clock.h"

#include <errno.h>
#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static struct {
    _Atomic int64_t epoch_us;     /* wall time at the run's start */
    _Atomic int64_t anchor_wall;  /* wall time when the warp last changed */
    _Atomic int64_t anchor_now;   /* clock time at that moment */
    _Atomic double warp;
    atomic_bool replay;
    _Atomic int64_t replay_now;
    atomic_bool ready;
} g_clock;

static _Thread_local bool g_held;
static _Thread_local int64_t g_held_at;

void auv_clock_hold(int64_t t)
{
    g_held_at = t;
    g_held = true;
}

void auv_clock_release(void) { g_held = false; }

static int64_t read_clock(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

int64_t auv_clock_wall_us(void) { return read_clock(CLOCK_REALTIME); }
int64_t auv_clock_mono_us(void) { return read_clock(CLOCK_MONOTONIC); }

static void set_defaults(int64_t epoch)
{
    atomic_store(&g_clock.epoch_us, epoch);
    atomic_store(&g_clock.anchor_wall, epoch);
    atomic_store(&g_clock.anchor_now, epoch);
    atomic_store(&g_clock.warp, 1.0);
    atomic_store(&g_clock.ready, true);
}

static void ensure_ready(void)
{
    if (!atomic_load(&g_clock.ready))
        set_defaults(auv_clock_wall_us());
}

static int parse_i64(const char *s, int64_t *out)
{
    char *end;
    errno = 0;
    long long v = strtoll(s, &end, 10);
    if (errno || end == s || *end) return -1;
    *out = v;
    return 0;
}

int auv_clock_init_from_env(char *err, unsigned errlen)
{
    int64_t wall = auv_clock_wall_us();
    int64_t epoch = wall;
    double warp = 1.0;
    int rc = 0;
    const char *s;

    if (err && errlen) err[0] = 0;
    if ((s = getenv("AUV_EPOCH_US")) && *s) {
        if (parse_i64(s, &epoch) || epoch <= 0 || epoch > wall + 60000000) {
            if (err) snprintf(err, errlen, "AUV_EPOCH_US=%s is not a past time in microseconds", s);
            epoch = wall;
            rc = -1;
        }
    }
    if ((s = getenv("AUV_WARP")) && *s) {
        char *end;
        double w = strtod(s, &end);
        if (end == s || *end || !isfinite(w) || w <= 0) {
            if (err) snprintf(err, errlen, "AUV_WARP=%s is not a positive number", s);
            rc = -1;
        } else {
            warp = w;
        }
    }
    atomic_store(&g_clock.epoch_us, epoch);
    atomic_store(&g_clock.anchor_wall, epoch);
    atomic_store(&g_clock.anchor_now, epoch);
    atomic_store(&g_clock.warp, warp);
    atomic_store(&g_clock.ready, true);
    s = getenv("AUV_CLOCK");
    if (s && strcmp(s, "replay") == 0) {
        atomic_store(&g_clock.replay_now, 0);
        atomic_store(&g_clock.replay, true);
    } else if (s && *s && strcmp(s, "real") != 0) {
        if (err) snprintf(err, errlen, "AUV_CLOCK=%s: expected 'real' or 'replay'", s);
        rc = -1;
    }
    return rc;
}

int64_t auv_clock_now(void)
{
    if (g_held) return g_held_at;
    return auv_clock_at_wall(auv_clock_wall_us());
}

int64_t auv_clock_at_wall(int64_t wall)
{
    ensure_ready();
    if (atomic_load(&g_clock.replay))
        return atomic_load(&g_clock.replay_now);
    int64_t aw = atomic_load(&g_clock.anchor_wall);
    int64_t an = atomic_load(&g_clock.anchor_now);
    double warp = atomic_load(&g_clock.warp);
    if (warp == 1.0) return an + (wall - aw);
    return an + (int64_t)llround((double)(wall - aw) * warp);
}

double auv_clock_elapsed(void)
{
    return (double)(auv_clock_now() - auv_clock_epoch_us()) * 1e-6;
}

double auv_clock_warp(void)
{
    ensure_ready();
    return atomic_load(&g_clock.warp);
}

int auv_clock_set_warp(double warp)
{
    if (!isfinite(warp) || warp <= 0) return -1;
    int64_t now = auv_clock_now();
    atomic_store(&g_clock.anchor_wall, auv_clock_wall_us());
    atomic_store(&g_clock.anchor_now, now);
    atomic_store(&g_clock.warp, warp);
    return 0;
}

int64_t auv_clock_epoch_us(void)
{
    ensure_ready();
    return atomic_load(&g_clock.epoch_us);
}

bool auv_clock_replay(void) { return atomic_load(&g_clock.replay); }

void auv_clock_set_replay(bool on)
{
    ensure_ready();
    if (on && !atomic_load(&g_clock.replay)) atomic_store(&g_clock.replay_now, 0);
    atomic_store(&g_clock.replay, on);
}

void auv_clock_observe(int64_t utime)
{
    int64_t cur = atomic_load(&g_clock.replay_now);
    while (utime > cur && !atomic_compare_exchange_weak(&g_clock.replay_now, &cur, utime)) {
    }
}

int64_t auv_clock_since(int64_t now, int64_t then)
{
    int64_t d;
    if (__builtin_sub_overflow(now, then, &d)) return then < 0 ? INT64_MAX : INT64_MIN;
    return d;
}

bool auv_clock_fresh(int64_t now, int64_t stamped, int64_t received, int64_t max_age)
{
    return auv_clock_since(now, stamped) <= max_age && auv_clock_since(now, received) <= max_age;
}

int64_t auv_device_clock_map(auv_device_clock *c, int64_t device_utime, int64_t arrival, int64_t max_step,
                             int64_t max_drift)
{
    if (c->anchored) {
        int64_t step = auv_clock_since(device_utime, c->last_device);
        if (step > 0 && step <= max_step) {
            int64_t mapped = c->last_mapped + step;
            int64_t lag = auv_clock_since(arrival, mapped);
            if (lag >= -max_drift && lag <= max_drift) {
                int64_t slew = step / 100;
                mapped += lag > slew ? slew : lag < -slew ? -slew : lag;
                c->last_device = device_utime;
                c->last_mapped = mapped;
                return mapped;
            }
        }
    }
    c->anchored = true;
    c->last_device = device_utime;
    c->last_mapped = arrival;
    return arrival;
}

int64_t auv_clock_real_us(int64_t clock_us)
{
    if (auv_clock_replay() || clock_us <= 0) return 0;
    return (int64_t)((double)clock_us / auv_clock_warp());
}

void auv_clock_sleep(int64_t clock_us)
{
    int64_t us = auv_clock_real_us(clock_us);
    if (us <= 0) return;
    struct timespec ts = {us / 1000000, (long)(us % 1000000) * 1000};
    while (nanosleep(&ts, &ts) == -1 && errno == EINTR) {
    }
}
