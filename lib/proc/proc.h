/* The common part of every process: options, configuration, LCM, logging, a 1 Hz
 * heartbeat, signals and one poll loop over the LCM fd, device fds and timers.
 *
 *   int main(int argc, char **argv) {
 *       auv_proc_spec spec = {.name = "dvl", .summary = "reads a PD0 DVL, publishes DVL and STATE"};
 *       int status;
 *       auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
 *       if (!p) return status;
 *       auv_dvl_t_subscribe(auv_proc_lcm(p), "DEPTH", on_depth, &ctx);
 *       auv_proc_add_timer(p, 100000, on_tick, &ctx);
 *       status = auv_proc_run(p);
 *       auv_proc_free(p);
 *       return status;
 *   }
 *
 * Common options: --config FILE, --set section.key=expr (repeatable), --lcm-url URL,
 * --name NAME, --help. The LCM URL defaults to $LCM_DEFAULT_URL, then to LCM's own
 * default with ttl=0 so the bus stays on this host unless configured otherwise.
 * SIGINT and SIGTERM only set a flag; the loop sees it (ppoll keeps them blocked
 * outside the wait, so none is missed) and returns 0 after releasing everything.
 */
#ifndef AUV_PROC_H
#define AUV_PROC_H

#include "config/config.h"

#include <auv_frame_event_t.h>

#include <lcm/lcm.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct auv_proc auv_proc;

/* Process-specific options. Called for an option the library does not know; arg is
 * the next argument (NULL at the end). Return 2 if both were used, 1 if only opt,
 * 0 if it is not an option of this process, -1 after reporting a bad value. */
typedef int (*auv_proc_option_fn)(void *user, const char *opt, const char *arg);

typedef struct {
    const char *name;          /* the process's default name: logs, heartbeat, config section */
    const char *summary;       /* one line for --help */
    const char *options_help;  /* lines describing the process's own options, for --help */
    auv_proc_option_fn option; /* may be NULL */
    void *user;
    bool positional;           /* accept arguments that are not options (auv_proc_args) */
    bool needs_config;         /* fail at start when --config is missing */
    bool no_journal;           /* not a process under test (the simulator, the log writer): no journal */
} auv_proc_spec;

/* Parses options, loads the configuration, opens the logs and LCM. On NULL, the
 * process should return *status (0 after --help, 64 on a usage error, 78 on a
 * configuration error, 69 when LCM cannot start), the reason already printed. */
auv_proc *auv_proc_start(int argc, char **argv, const auv_proc_spec *spec, int *status);
void auv_proc_free(auv_proc *p);

lcm_t *auv_proc_lcm(auv_proc *p);
/* Camera frames (SIM_FRAME_*, FRAME_*) travel on an LCM group of their own, so that a
 * process that does not subscribe to them never receives them (docs/running.md, The
 * frames' group). Publish and subscribe frames on this lcm_t: it is joined on first use
 * and read by the loop like the main one; in a replay, on a log, or when the frames'
 * URL is the main one, it is auv_proc_lcm(p). */
lcm_t *auv_proc_frames_lcm(auv_proc *p);
/* Subscribes handler to a channel of frame events on auv_proc_frames_lcm(p) (unsubscribe
 * there), keeping at most AUV_FRAMES_QUEUE_DEPTH of its frames waiting in liblcm's queue
 * (liblcm's default is 30 a subscription). A frame is tens of KB, and a process that lags
 * needs the next frame, not a backlog: with the default, a behavior whose handlers could
 * not keep up was handed up to 30 frames a camera a tick, its heartbeat lapsed and its
 * memory grew by megabytes (docs/running.md). liblcm drops a frame that arrives while the
 * queue is full; the frames' logger, a process of its own, still records it. In a replay
 * from a log nothing waits. */
#define AUV_FRAMES_QUEUE_DEPTH 2
auv_frame_event_t_subscription_t *auv_proc_subscribe_frames(auv_proc *p, const char *channel,
                                                             auv_frame_event_t_handler_t handler, void *user);
/* The frames' URL for a main URL: $AUV_FRAMES_URL if set (the supervisor sets it from
 * lcm.frames_url), else for udpm the same group on the next port. Writes it to out and
 * returns 1 if frames go elsewhere than url, 0 if on url itself. */
int auv_proc_frames_url(const char *url, char *out, size_t n);
const char *auv_proc_name(const auv_proc *p);
/* The evaluated configuration (an empty one when no --config was given). */
const auv_config *auv_proc_config(const auv_proc *p);
/* Positional arguments, when spec.positional. */
char **auv_proc_args(const auv_proc *p, int *argc);

/* Configuration getters for "<section>.<key>" that report a mistyped value in the
 * error log (with the key and where it was defined) and give the default (the
 * process's auv_config_reader, with a report that logs every error). */
double auv_proc_real(auv_proc *p, const char *key, double def);
const char *auv_proc_string(auv_proc *p, const char *key, const char *def);
bool auv_proc_bool(auv_proc *p, const char *key, bool def);
void auv_proc_vec3(auv_proc *p, const char *key, const double def[3], double out[3]);

typedef void (*auv_proc_fd_fn)(auv_proc *p, int fd, short revents, void *user);
typedef void (*auv_proc_timer_fn)(auv_proc *p, void *user);

/* Watches fd for events (POLLIN, ...). One watch per fd; returns 0 or -1 when full. */
int auv_proc_watch_fd(auv_proc *p, int fd, short events, auv_proc_fd_fn fn, void *user);
void auv_proc_unwatch_fd(auv_proc *p, int fd);
/* A repeating timer, period in clock microseconds (so it follows the warp). Returns
 * an id >= 0, or -1 when full. Timers do not run in replay mode: there, time comes
 * from the messages, and whatever a process does on a tick must come through LCM. */
int auv_proc_add_timer(auv_proc *p, int64_t period_us, auv_proc_timer_fn fn, void *user);
void auv_proc_remove_timer(auv_proc *p, int id);
void auv_proc_set_timer_period(auv_proc *p, int id, int64_t period_us);

/* Runs until a signal or auv_proc_stop. Returns the status to exit with. */
int auv_proc_run(auv_proc *p);
void auv_proc_stop(auv_proc *p, int status);
bool auv_proc_stopping(const auv_proc *p);

/* For running a process's handlers under a test driver in the same program
 * (test/fuzz/fuzz_lcm_handlers.c): once a driver is set, auv_proc_run calls
 * it instead of its own loop and returns its result (0: the usual status).
 * The driver calls auv_proc_step, one pass of the loop (due timers, then what
 * LCM and the watched fds have, waiting at most max_wait_us), which returns 1
 * when the process should end. A process never sets a driver itself. */
typedef int (*auv_proc_driver_fn)(auv_proc *p);
void auv_proc_set_driver(auv_proc_driver_fn fn);
int auv_proc_step(auv_proc *p, int64_t max_wait_us);

/* ---- Replay (docs/running.md, Replay). Live, under a run directory (AUV_RUN_DIR;
 * AUV_JOURNAL=0 turns it off), every process journals what drove it, each with the
 * clock at its dispatch: <run>/<name>.journal. Every message handled, timer run and
 * device input, and the clock is held at the dispatch's instant while it runs, so
 * that a replay of the journal (--replay-in, made by script/auv-replay) gives the
 * same outputs. Handlers take input from devices through these calls. */
bool auv_proc_replaying(const auv_proc *p);
/* --replay-out, for a process that writes its replay's outputs itself (behavior). */
const char *auv_proc_replay_out(const auv_proc *p);
/* Bytes a device gave that drive the process (a serial line read when readable):
 * journaled live. In replay the device is not opened; fn gets them instead. */
typedef void (*auv_proc_device_fn)(auv_proc *p, const void *data, size_t len, void *user);
void auv_proc_device_input(auv_proc *p, const char *label, const void *data, size_t len);
int auv_proc_replay_device(auv_proc *p, const char *label, auv_proc_device_fn fn, void *user);
/* What a synchronous read inside a handler returned (a register read): journaled
 * live; in replay, taken back in order (length, or -1 when the journal has none). */
void auv_proc_device_read(auv_proc *p, const char *label, const void *data, size_t len);
long auv_proc_replay_read(auv_proc *p, const char *label, void *buf, size_t cap);
/* What the process wrote to a device: journaled live, the replay's output in replay. */
void auv_proc_device_write(auv_proc *p, const char *label, const void *data, size_t len);

/* The heartbeat's state and status text (heartbeat_t STATE_ constants). */
void auv_proc_set_state(auv_proc *p, int8_t state, const char *status);
/* A named counter published in the heartbeat; returns a pointer to increment. */
int64_t *auv_proc_counter(auv_proc *p, const char *name);

#ifdef __cplusplus
}
#endif
#endif
