/* The one clock every process takes its time from.
 *
 * Real mode: time is the wall clock, sped up by a warp factor around an epoch
 * shared by every process of a run, so that with AUV_WARP=20 the federation and
 * the simulator run twenty times faster than real time and agree on "now":
 *     now = epoch + (wall - epoch) * warp
 * The supervisor sets AUV_EPOCH_US and AUV_WARP in the environment; a process
 * started alone uses its own start as the epoch and warp 1.
 *
 * Replay mode (AUV_CLOCK=replay, or auv_clock_set_replay): time is the largest
 * utime seen in received messages, so a log played as fast as possible drives a
 * process on the log's own time. Nothing in replay mode sleeps on the wall clock.
 *
 * Durations given to auv_clock_real_us() are in clock time; the result is how
 * long to wait on the wall clock (duration / warp).
 */
#ifndef AUV_CLOCK_H
#define AUV_CLOCK_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Reads AUV_WARP, AUV_EPOCH_US and AUV_CLOCK from the environment. Returns 0, or -1
 * with a message in err when one of them is malformed (the clock then stays
 * real-time at warp 1). Safe to call more than once. */
int auv_clock_init_from_env(char *err, unsigned errlen);

/* Microseconds of clock time: warped wall time, or the replayed time. */
int64_t auv_clock_now(void);
/* The clock time at a given wall time (auv_clock_wall_us), such as a kernel's
 * receive timestamp: now() is auv_clock_at_wall(wall now). In replay mode, now. */
int64_t auv_clock_at_wall(int64_t wall_us);
/* Seconds of clock time since the epoch (the run's start). */
double auv_clock_elapsed(void);
/* The unwarped wall clock and the monotonic clock, microseconds: for log stamps and
 * for measuring this machine's own latencies, never for the vehicle's time. */
int64_t auv_clock_wall_us(void);
int64_t auv_clock_mono_us(void);

double auv_clock_warp(void);
/* warp must be finite and > 0; returns -1 otherwise. Re-anchors so now() stays continuous. */
int auv_clock_set_warp(double warp);
int64_t auv_clock_epoch_us(void);

bool auv_clock_replay(void);
void auv_clock_set_replay(bool on);
/* Replay mode: advance time to utime if it is later than now (never backwards). */
void auv_clock_observe(int64_t utime);

/* The time of the event being handled: while held, now() on this thread returns t.
 * lib/proc holds it for each dispatch (a message, a timer, a device's input), so
 * that everything a handler computes and stamps is of one instant, the instant its
 * journal records (docs/running.md, Replay): a replay then gives the same values. */
void auv_clock_hold(int64_t t);
void auv_clock_release(void);

/* now - then in microseconds, saturated to the int64 range: a time taken from a
 * message may be anything, and the difference must not overflow. */
int64_t auv_clock_since(int64_t now, int64_t then);
/* A message stamped `stamped` (its utime) that arrived at `received` (this
 * clock) is fresh at `now` while neither is more than max_age old: a stamp
 * from the future (a bad clock, a bad message) keeps nothing fresh for longer
 * than max_age after it came. */
bool auv_clock_fresh(int64_t now, int64_t stamped, int64_t received, int64_t max_age);

/* A device's own clock (an instrument's RTC) carried onto this one, to time its
 * samples by when they were measured rather than when they were read. Samples read
 * together (a late read, a backlog in the line's buffer) keep the device's spacing,
 * where their arrival times would be microseconds apart and any rate taken from
 * them absurd. The timeline starts at an arrival; each step is the device's own,
 * slewed toward the arrivals by at most 1% of it (so a device clock that runs fast
 * or slow is followed, and no interval is off by more than 1%). It starts again at
 * the arrival when the device's clock stands still or goes back, steps more than
 * max_step, or strays more than max_drift from the arrivals. */
typedef struct {
    int64_t last_device; /* the device's time of the last sample */
    int64_t last_mapped; /* and its time on this clock */
    bool anchored;
} auv_device_clock;

/* This clock's time of a sample stamped device_utime by the device, read at arrival. */
int64_t auv_device_clock_map(auv_device_clock *c, int64_t device_utime, int64_t arrival, int64_t max_step,
                             int64_t max_drift);

/* Wall-clock microseconds to wait for a clock-time duration (0 in replay mode). */
int64_t auv_clock_real_us(int64_t clock_us);
/* Sleeps for a clock-time duration; returns at once in replay mode. */
void auv_clock_sleep(int64_t clock_us);

#ifdef __cplusplus
}
#endif
#endif
