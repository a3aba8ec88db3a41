#include "proc/proc.h"

#include "clock/clock.h"
#include "log/log.h"

#include <auv_heartbeat_t.h>
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define MAX_FDS 16
#define MAX_TIMERS 16
#define MAX_COUNTERS 32
#define MAX_OVERRIDES 64
#define PROC_RECV_BUF (8 << 20)

typedef struct {
    int fd;
    short events;
    auv_proc_fd_fn fn;
    void *user;
} fd_watch;

typedef struct {
    bool used;
    int64_t period_us; /* clock time */
    int64_t next;      /* clock time of the next run */
    auv_proc_timer_fn fn;
    void *user;
} timer;

struct auv_proc {
    char name[64];
    lcm_t *lcm;
    auv_config *config;
    auv_config_reader reader; /* the getters below: every mistyped key logged */
    char **args;
    int n_args;
    fd_watch fds[MAX_FDS];
    int n_fds;
    timer timers[MAX_TIMERS];
    int64_t next_heartbeat_wall;
    int64_t start_mono;
    int8_t state;
    char status[96];
    const char *counter_names[MAX_COUNTERS];
    int64_t counters[MAX_COUNTERS];
    int n_counters;
    int exit_status;
    bool stop;
    bool log_input; /* LCM reads a log file (replay): nothing is published on it, its end ends the run */
};

/* The only thing the signal handler touches. */
static volatile sig_atomic_t g_signalled;

static void on_signal(int sig)
{
    g_signalled = sig;
}

static void usage(const auv_proc_spec *spec, FILE *out)
{
    fprintf(out,
            "usage: auv-%s [options]%s\n%s\n\n"
            "  --config FILE          the configuration (evaluated by the script engine)\n"
            "  --set SECTION.KEY=EXPR override a configuration value (repeatable)\n"
            "  --lcm-url URL          LCM provider (default $LCM_DEFAULT_URL, else udpm ttl=0)\n"
            "  --name NAME            process name for logs, heartbeat and config section (default %s)\n"
            "  --help                 this text\n%s",
            spec->name, spec->positional ? " [args...]" : "", spec->summary ? spec->summary : "", spec->name,
            spec->options_help ? spec->options_help : "");
}

/* The process's configuration reader reports every mistyped key in the error log
 * (the process goes on with the default). */
static void report_config(void *user, const char *key, const char *message)
{
    (void)user;
    auv_error(key, "%s", message);
}

auv_proc *auv_proc_start(int argc, char **argv, const auv_proc_spec *spec, int *status)
{
    const char *config_path = NULL, *lcm_url = NULL, *name = spec->name;
    const char *overrides[MAX_OVERRIDES];
    size_t n_overrides = 0;
    char err[4096];
    *status = 64;

    auv_proc *p = calloc(1, sizeof *p);
    if (!p) {
        fprintf(stderr, "auv-%s: out of memory\n", spec->name);
        *status = 71;
        return NULL;
    }
    p->args = calloc((size_t)argc + 1, sizeof *p->args);
    if (!p->args) {
        free(p);
        *status = 71;
        return NULL;
    }
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *next = i + 1 < argc ? argv[i + 1] : NULL;
        bool takes_arg = !strcmp(a, "--config") || !strcmp(a, "--set") || !strcmp(a, "--lcm-url") ||
                         !strcmp(a, "--name");
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(spec, stdout);
            *status = 0;
            goto fail;
        }
        if (takes_arg && !next) {
            fprintf(stderr, "auv-%s: %s needs a value\n", spec->name, a);
            goto fail;
        }
        if (!strcmp(a, "--config")) config_path = argv[++i];
        else if (!strcmp(a, "--lcm-url")) lcm_url = argv[++i];
        else if (!strcmp(a, "--name")) name = argv[++i];
        else if (!strcmp(a, "--set")) {
            if (n_overrides == MAX_OVERRIDES || !strchr(next, '=')) {
                fprintf(stderr, "auv-%s: --set %s: expected SECTION.KEY=EXPR (at most %d)\n", spec->name, next,
                        MAX_OVERRIDES);
                goto fail;
            }
            overrides[n_overrides++] = argv[++i];
        } else {
            int used = spec->option ? spec->option(spec->user, a, next) : 0;
            if (used < 0) goto fail;
            if (used > 0) {
                i += used - 1;
            } else if (a[0] == '-' && a[1]) {
                fprintf(stderr, "auv-%s: unknown option %s (see --help)\n", spec->name, a);
                goto fail;
            } else if (spec->positional) {
                p->args[p->n_args++] = argv[i];
            } else {
                fprintf(stderr, "auv-%s: unexpected argument %s (see --help)\n", spec->name, a);
                goto fail;
            }
        }
    }
    snprintf(p->name, sizeof p->name, "%s", name);

    if (auv_clock_init_from_env(err, sizeof err))
        fprintf(stderr, "auv-%s: warning: %s\n", p->name, err);
    if (auv_log_open(p->name, err, sizeof err))
        fprintf(stderr, "auv-%s: warning: %s; logging to stderr only\n", p->name, err);

    if (config_path) {
        p->config = auv_config_load(config_path, overrides, n_overrides, err, sizeof err);
    } else if (spec->needs_config) {
        fprintf(stderr, "auv-%s: --config FILE is required\n", p->name);
        goto fail;
    } else {
        p->config = auv_config_load_string("(no configuration)", "", overrides, n_overrides, err, sizeof err);
    }
    if (!p->config) {
        auv_error(config_path, "configuration not loaded:\n%s", err);
        fprintf(stderr, "%s", err);
        *status = 78;
        goto fail;
    }
    auv_config_reader_init(&p->reader, p->config);
    p->reader.report = report_config;

    if (!lcm_url || !*lcm_url) lcm_url = getenv("LCM_DEFAULT_URL");
    if (!lcm_url || !*lcm_url) lcm_url = "udpm://239.255.76.67:7667?ttl=0";
    /* Every process on a multicast bus receives every channel, camera frames included:
     * a receive buffer of a few MB keeps a burst of frames from crowding out the small
     * messages the process is waiting for. Linux caps it at net.core.rmem_max (make deps). */
    char url_buf[1024];
    if (!strncmp(lcm_url, "udpm://", 7) && !strstr(lcm_url, "recv_buf_size=")) {
        snprintf(url_buf, sizeof url_buf, "%s%crecv_buf_size=%d", lcm_url, strchr(lcm_url, '?') ? '&' : '?',
                 PROC_RECV_BUF);
        lcm_url = url_buf;
    }
    p->lcm = lcm_create(lcm_url);
    if (!p->lcm) {
        auv_error(lcm_url, "cannot start LCM (is there a multicast route? make deps adds one)");
        *status = 69;
        goto fail;
    }
    p->log_input = !strncmp(lcm_url, "file://", 7) && !strstr(lcm_url, "mode=w");
    if (!p->log_input) auv_log_set_lcm(p->lcm);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: the wait must return */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    sigset_t block;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    sigprocmask(SIG_BLOCK, &block, NULL);

    p->start_mono = auv_clock_mono_us();
    p->state = AUV_HEARTBEAT_T_STATE_STARTING;
    snprintf(p->status, sizeof p->status, "starting");
    auv_info("started (pid %d, lcm %s, config %s, warp %g%s)", (int)getpid(), lcm_url,
             config_path ? config_path : "none", auv_clock_warp(), auv_clock_replay() ? ", replay" : "");
    *status = 0;
    return p;
fail:
    auv_proc_free(p);
    return NULL;
}

void auv_proc_free(auv_proc *p)
{
    if (!p) return;
    if (p->lcm) {
        auv_log_set_lcm(NULL);
        lcm_destroy(p->lcm);
    }
    auv_config_free(p->config);
    free(p->args);
    free(p);
    auv_log_close();
}

lcm_t *auv_proc_lcm(auv_proc *p) { return p->lcm; }
const char *auv_proc_name(const auv_proc *p) { return p->name; }
const auv_config *auv_proc_config(const auv_proc *p) { return p->config; }
char **auv_proc_args(const auv_proc *p, int *argc)
{
    *argc = p->n_args;
    return p->args;
}

double auv_proc_real(auv_proc *p, const char *key, double def) { return auv_config_read_real(&p->reader, key, def); }

const char *auv_proc_string(auv_proc *p, const char *key, const char *def)
{
    return auv_config_read_string(&p->reader, key, def);
}

bool auv_proc_bool(auv_proc *p, const char *key, bool def) { return auv_config_read_bool(&p->reader, key, def); }

void auv_proc_vec3(auv_proc *p, const char *key, const double def[3], double out[3])
{
    auv_config_read_vec3(&p->reader, key, def, out);
}

int auv_proc_watch_fd(auv_proc *p, int fd, short events, auv_proc_fd_fn fn, void *user)
{
    for (int i = 0; i < p->n_fds; i++) {
        if (p->fds[i].fd == fd) {
            p->fds[i] = (fd_watch){fd, events, fn, user};
            return 0;
        }
    }
    if (p->n_fds == MAX_FDS) return -1;
    p->fds[p->n_fds++] = (fd_watch){fd, events, fn, user};
    return 0;
}

void auv_proc_unwatch_fd(auv_proc *p, int fd)
{
    for (int i = 0; i < p->n_fds; i++) {
        if (p->fds[i].fd == fd) {
            p->fds[i] = p->fds[--p->n_fds];
            return;
        }
    }
}

int auv_proc_add_timer(auv_proc *p, int64_t period_us, auv_proc_timer_fn fn, void *user)
{
    if (period_us <= 0) return -1;
    for (int i = 0; i < MAX_TIMERS; i++) {
        if (!p->timers[i].used) {
            p->timers[i] = (timer){true, period_us, auv_clock_now() + period_us, fn, user};
            return i;
        }
    }
    return -1;
}

void auv_proc_remove_timer(auv_proc *p, int id)
{
    if (id >= 0 && id < MAX_TIMERS) p->timers[id].used = false;
}

void auv_proc_set_timer_period(auv_proc *p, int id, int64_t period_us)
{
    if (id < 0 || id >= MAX_TIMERS || !p->timers[id].used || period_us <= 0) return;
    p->timers[id].period_us = period_us;
    p->timers[id].next = auv_clock_now() + period_us;
}

void auv_proc_stop(auv_proc *p, int status)
{
    p->stop = true;
    p->exit_status = status;
}

bool auv_proc_stopping(const auv_proc *p) { return p->stop || g_signalled; }

void auv_proc_set_state(auv_proc *p, int8_t state, const char *status)
{
    p->state = state;
    snprintf(p->status, sizeof p->status, "%s", status ? status : "");
}

int64_t *auv_proc_counter(auv_proc *p, const char *name)
{
    for (int i = 0; i < p->n_counters; i++)
        if (!strcmp(p->counter_names[i], name)) return &p->counters[i];
    if (p->n_counters == MAX_COUNTERS) {
        static int64_t overflow; /* counts still work, they are just not published */
        return &overflow;
    }
    p->counter_names[p->n_counters] = name;
    p->counters[p->n_counters] = 0;
    return &p->counters[p->n_counters++];
}

static void publish_heartbeat(auv_proc *p)
{
    if (p->log_input) return;
    /* Every process says in its heartbeat whether its logs lost lines (a disk full for
     * longer than the backlog holds); the load bench checks it is 0. */
    *auv_proc_counter(p, "log_lines_dropped") = auv_log_lines_dropped();
    /* Its CPU time, so a console can show each process's load (on any computer). */
    struct timespec cpu;
    if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &cpu) == 0)
        *auv_proc_counter(p, "cpu_us") = (int64_t)cpu.tv_sec * 1000000 + cpu.tv_nsec / 1000;
    auv_heartbeat_t hb = {
        .utime = auv_clock_now(),
        .name = p->name,
        .pid = (int32_t)getpid(),
        .state = p->state,
        .status = p->status,
        .uptime_us = auv_clock_mono_us() - p->start_mono,
        .n_counters = p->n_counters,
        .counter_names = (char **)p->counter_names,
        .counters = p->counters,
    };
    auv_heartbeat_t_publish(p->lcm, "HEARTBEAT", &hb);
}

/* Wall-clock microseconds until the next heartbeat or timer is due. */
static int64_t run_due(auv_proc *p)
{
    int64_t wall = auv_clock_wall_us();
    int64_t hb_period = (int64_t)(1e6 / auv_clock_warp());
    if (auv_clock_replay()) hb_period = 1000000;
    if (wall >= p->next_heartbeat_wall) {
        publish_heartbeat(p);
        p->next_heartbeat_wall = wall + hb_period;
    }
    int64_t wait = p->next_heartbeat_wall - wall;
    if (auv_clock_replay()) return wait;
    for (int i = 0; i < MAX_TIMERS && !p->stop; i++) {
        timer *t = &p->timers[i];
        if (!t->used) continue;
        int64_t now = auv_clock_now();
        if (now >= t->next) {
            t->next += t->period_us;
            /* After a stall, run once and start again from now rather than in a burst. */
            if (t->next <= now) t->next = now + t->period_us;
            t->fn(p, t->user);
            if (!t->used) continue;
            now = auv_clock_now();
        }
        int64_t w = auv_clock_real_us(t->next - now);
        if (w < wait) wait = w;
    }
    return wait < 0 ? 0 : wait;
}

/* One pass of the loop: due timers and heartbeat, then a wait of at most
 * max_wait_us (-1: until the next timer) for LCM and the watched fds, and
 * their handlers. Returns 1 when the run should end (stop, signal, end of a
 * replayed log), else 0. */
static int run_pass(auv_proc *p, int64_t max_wait_us, const sigset_t *unblocked)
{
    struct pollfd pfds[MAX_FDS + 1];
    fd_watch watched[MAX_FDS];
    if (p->stop || g_signalled) return 1;
    int64_t wait_us = run_due(p);
    if (p->stop) return 1;
    if (max_wait_us >= 0 && wait_us > max_wait_us) wait_us = max_wait_us;
    /* A copy, so handlers may add or remove watches while we dispatch. */
    int n = p->n_fds;
    memcpy(watched, p->fds, (size_t)n * sizeof *watched);
    pfds[0] = (struct pollfd){lcm_get_fileno(p->lcm), POLLIN, 0};
    for (int i = 0; i < n; i++) pfds[i + 1] = (struct pollfd){watched[i].fd, watched[i].events, 0};
    struct timespec ts = {wait_us / 1000000, (long)(wait_us % 1000000) * 1000};
    int r = ppoll(pfds, (nfds_t)n + 1, &ts, unblocked);
    if (r < 0) {
        if (errno == EINTR) return 0;
        auv_error("poll", "%s", strerror(errno));
        auv_clock_sleep(10000);
        return 0;
    }
    if ((pfds[0].revents & POLLIN) && lcm_handle(p->lcm) != 0 && p->log_input) {
        auv_info("end of the log");
        return 1;
    }
    for (int i = 0; i < n && !p->stop; i++) {
        if (!pfds[i + 1].revents) continue;
        /* Skip a watch removed by an earlier handler in this pass. */
        bool still = false;
        for (int j = 0; j < p->n_fds; j++) still |= p->fds[j].fd == watched[i].fd;
        if (still) watched[i].fn(p, watched[i].fd, pfds[i + 1].revents, watched[i].user);
    }
    return p->stop || g_signalled;
}

static auv_proc_driver_fn g_driver;

void auv_proc_set_driver(auv_proc_driver_fn fn) { g_driver = fn; }

int auv_proc_step(auv_proc *p, int64_t max_wait_us)
{
    sigset_t unblocked;
    pthread_sigmask(SIG_SETMASK, NULL, &unblocked);
    return run_pass(p, max_wait_us < 0 ? 0 : max_wait_us, &unblocked);
}

int auv_proc_run(auv_proc *p)
{
    sigset_t unblocked;
    sigprocmask(SIG_SETMASK, NULL, &unblocked);
    sigdelset(&unblocked, SIGINT);
    sigdelset(&unblocked, SIGTERM);
    if (p->state == AUV_HEARTBEAT_T_STATE_STARTING) auv_proc_set_state(p, AUV_HEARTBEAT_T_STATE_OK, "ok");
    p->next_heartbeat_wall = 0;
    if (g_driver) {
        int rc = g_driver(p);
        if (rc) p->exit_status = rc;
    } else {
        while (!run_pass(p, -1, &unblocked)) {
        }
    }
    auv_proc_set_state(p, AUV_HEARTBEAT_T_STATE_STOPPING, "stopping");
    publish_heartbeat(p);
    if (g_signalled) auv_info("stopping on signal %d", (int)g_signalled);
    return p->exit_status;
}
