#include "proc/proc.h"

#include "clock/clock.h"
#include "framing/framing.h"
#include "log/log.h"

#include <auv_heartbeat_t.h>
#include <errno.h>
#include <lcm/eventlog.h>
#include <poll.h>
#include <pthread.h>
#include <regex.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <zlib.h>

#define MAX_FDS 16
#define MAX_TIMERS 16
#define MAX_COUNTERS 32
#define MAX_OVERRIDES 64
#define PROC_RECV_BUF (8 << 20)
#define MAX_DEVICES 4
#define MAX_READS 64
#define MAX_PROCS 16
#define MAX_SUBS 64

typedef struct {
    int fd;
    short events;
    auv_proc_fd_fn fn;
    void *user;
} fd_watch;

typedef struct {
    char label[32];
    auv_proc_device_fn fn;
    void *user;
    /* replay: synchronous reads recorded for this device, taken in order */
    uint8_t *reads[MAX_READS];
    size_t read_len[MAX_READS];
    int n_reads;
} device;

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
    char lcm_url[1200];   /* as given (before the receive buffer is added): the frames' URL follows it */
    lcm_t *frames_lcm;    /* the camera frames' group (auv_proc_frames_lcm), NULL until asked for */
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
    /* The journal (live): what drove this process, when (docs/running.md, Replay). */
    lcm_eventlog_t *journal;
    uint64_t handle_gen, journaled_gen; /* one record per message, however many subscriptions */
    int64_t journal_flushed;            /* monotonic time of its last flush */
    /* Replay of a journal: its input (--replay-in) and where the outputs go (--replay-out). */
    const char *replay_in, *replay_out;
    lcm_eventlog_t *outputs;
    lcm_eventlog_t *input;
    lcm_eventlog_event_t *next; /* read ahead of the loop (start_replay) */
    device devices[MAX_DEVICES];
    int n_devices;
};

/* A udpm URL with the process's receive buffer: a burst of messages (on the frames'
 * group, camera frames; on the bus, the state and the sensors at warp) must not crowd out
 * the ones the process is waiting for. Linux caps it at net.core.rmem_max (make deps). */
static const char *with_recv_buf(const char *url, char *buf, size_t n)
{
    if (strncmp(url, "udpm://", 7) != 0 || strstr(url, "recv_buf_size=")) return url;
    snprintf(buf, n, "%s%crecv_buf_size=%d", url, strchr(url, '?') ? '&' : '?', PROC_RECV_BUF);
    return buf;
}

static auv_proc *g_procs[MAX_PROCS]; /* the processes of this program, to find one by its lcm_t */

static auv_proc *proc_of(const lcm_t *lcm)
{
    for (int i = 0; i < MAX_PROCS; i++)
        if (g_procs[i] && (g_procs[i]->lcm == lcm || g_procs[i]->frames_lcm == lcm)) return g_procs[i];
    return NULL;
}

/* The only thing the signal handler touches. */
static volatile sig_atomic_t g_signalled;

static void on_signal(int sig)
{
    g_signalled = sig;
}

/* ---------------------------------------------------------------- the journal
 * An LCM event log, <run>/<name>.journal, of what drove the process, each event
 * stamped with the clock at its dispatch (held for the whole dispatch):
 *   @start        the start (data: the arguments, NUL-separated)
 *   @lcm/CHANNEL  a message handled (data: its CRC-32, Adler-32 and length,
 *                 big-endian uint32 each; the message itself is in mission.lcmlog)
 *   @timer        a timer ran (data: its id, big-endian int32)
 *   @dev/LABEL    bytes a device gave (a serial line's read)
 *   @read/LABEL   what a synchronous read inside the next dispatch returned
 *   @write/LABEL  what the process wrote to a device (an output, compared)
 *   @end          the loop ended (what the process does after is of this time)
 * Dispatch records are written when the dispatch is over, so that the reads made
 * inside it come first, as a replay needs them. */

/* 0, or -1 when the log could not take the event (the replay's outputs: a full disk). */
static int journal_event(lcm_eventlog_t *log, const char *channel, const void *data, size_t len, int64_t t)
{
    lcm_eventlog_event_t ev = {
        .timestamp = t,
        .channellen = (int32_t)strlen(channel),
        .datalen = (int32_t)len,
        .channel = (char *)channel,
        .data = (void *)data,
    };
    return lcm_eventlog_write_event(log, &ev) == 0 && !ferror(log->f) ? 0 : -1;
}

/* The journal is written in the background of the control path: buffered, and handed to
 * the kernel at most every JOURNAL_FLUSH_US (a process killed loses at most that much of
 * it). A write that fails (a full disk) ends the journal, said once: the replay of this
 * start then stops where it does. */
#define JOURNAL_FLUSH_US 200000

static void journal(auv_proc *p, const char *channel, const void *data, size_t len)
{
    if (!p->journal) return;
    int rc = journal_event(p->journal, channel, data, len, auv_clock_now());
    int64_t mono = auv_clock_mono_us();
    if (rc == 0 && mono - p->journal_flushed >= JOURNAL_FLUSH_US) {
        rc = fflush(p->journal->f) == 0 ? 0 : -1;
        p->journal_flushed = mono;
    }
    if (rc != 0) {
        auv_warn("journal", "cannot write the journal (%s): it ends here, and a replay of this run stops here",
                 strerror(errno));
        lcm_eventlog_destroy(p->journal);
        p->journal = NULL;
    }
}

static void journal_prefixed(auv_proc *p, const char *prefix, const char *label, const void *data, size_t len)
{
    char channel[300];
    snprintf(channel, sizeof channel, "%s%s", prefix, label);
    journal(p, channel, data, len);
}

static device *find_device(auv_proc *p, const char *label)
{
    for (int i = 0; i < p->n_devices; i++)
        if (!strcmp(p->devices[i].label, label)) return &p->devices[i];
    return NULL;
}

static device *add_device(auv_proc *p, const char *label)
{
    device *d = find_device(p, label);
    if (d || p->n_devices == MAX_DEVICES) return d;
    d = &p->devices[p->n_devices++];
    memset(d, 0, sizeof *d);
    snprintf(d->label, sizeof d->label, "%s", label);
    return d;
}

bool auv_proc_replaying(const auv_proc *p) { return p->replay_in != NULL; }

void auv_proc_device_input(auv_proc *p, const char *label, const void *data, size_t len)
{
    if (!p->replay_in) journal_prefixed(p, "@dev/", label, data, len);
}

int auv_proc_replay_device(auv_proc *p, const char *label, auv_proc_device_fn fn, void *user)
{
    device *d = add_device(p, label);
    if (!d) return -1;
    d->fn = fn;
    d->user = user;
    return 0;
}

void auv_proc_device_read(auv_proc *p, const char *label, const void *data, size_t len)
{
    if (!p->replay_in) journal_prefixed(p, "@read/", label, data, len);
}

long auv_proc_replay_read(auv_proc *p, const char *label, void *buf, size_t cap)
{
    device *d = find_device(p, label);
    if (!d || !d->n_reads) return -1;
    size_t n = d->read_len[0] < cap ? d->read_len[0] : cap;
    memcpy(buf, d->reads[0], n);
    free(d->reads[0]);
    memmove(d->reads, d->reads + 1, (size_t)(d->n_reads - 1) * sizeof *d->reads);
    memmove(d->read_len, d->read_len + 1, (size_t)(d->n_reads - 1) * sizeof *d->read_len);
    d->n_reads--;
    return (long)n;
}

void auv_proc_device_write(auv_proc *p, const char *label, const void *data, size_t len)
{
    char channel[300];
    snprintf(channel, sizeof channel, "@write/%s", label);
    if (p->replay_in) {
        if (p->outputs && journal_event(p->outputs, channel, data, len, auv_clock_now()))
            auv_error(p->replay_out, "cannot write the replay's outputs: %s", strerror(errno));
    } else {
        journal(p, channel, data, len);
    }
}

static void open_journal(auv_proc *p, int argc, char **argv)
{
    const char *dir = getenv("AUV_RUN_DIR"), *on = getenv("AUV_JOURNAL");
    if (!dir || !*dir || (on && !strcmp(on, "0")) || p->log_input) return;
    char path[1200];
    snprintf(path, sizeof path, "%s/%s.journal", dir, p->name);
    p->journal = lcm_eventlog_create(path, "a");
    if (p->journal) setvbuf(p->journal->f, NULL, _IOFBF, 1 << 16);
    if (!p->journal) {
        auv_warn(path, "cannot write the journal (%s): this run cannot be replayed into %s", strerror(errno),
                 p->name);
        return;
    }
    size_t len = 0;
    for (int i = 0; i < argc; i++) len += strlen(argv[i]) + 1;
    char *args = malloc(len ? len : 1);
    if (!args) return;
    size_t at = 0;
    for (int i = 0; i < argc; i++) {
        size_t n = strlen(argv[i]) + 1;
        memcpy(args + at, argv[i], n);
        at += n;
    }
    journal(p, "@start", args, len);
    free(args);
}

static void queue_read(auv_proc *p, const char *label, const void *data, size_t len)
{
    device *d = add_device(p, label);
    if (!d || d->n_reads == MAX_READS || !(d->reads[d->n_reads] = malloc(len ? len : 1))) {
        auv_warn(label, "more than %d reads queued in one dispatch of the replay: one dropped", MAX_READS);
        return;
    }
    memcpy(d->reads[d->n_reads], data, len);
    d->read_len[d->n_reads++] = len;
}

/* Replay: the clock is the journal's, the first event (@start) the start. */
static int start_replay(auv_proc *p, char *err, size_t errlen)
{
    lcm_eventlog_t *in = lcm_eventlog_create(p->replay_in, "r");
    if (!in) {
        snprintf(err, errlen, "%s: cannot read the replay's input: %s", p->replay_in, strerror(errno));
        return -1;
    }
    lcm_eventlog_event_t *ev = lcm_eventlog_read_next_event(in);
    if (!ev || strcmp(ev->channel, "@start")) {
        snprintf(err, errlen, "%s: not a replay input (its first event is not @start)", p->replay_in);
        if (ev) lcm_eventlog_free_event(ev);
        lcm_eventlog_destroy(in);
        return -1;
    }
    auv_clock_set_replay(true);
    auv_clock_observe(ev->timestamp);
    auv_clock_hold(ev->timestamp);
    lcm_eventlog_free_event(ev);
    p->input = in;
    /* What the process read while it started (a device's state) is there before its
     * loop runs: queued now, up to the first event of the loop. */
    while ((ev = lcm_eventlog_read_next_event(in)) && (!strncmp(ev->channel, "@read/", 6) ||
                                                      !strncmp(ev->channel, "@write/", 7))) {
        if (ev->channel[1] == 'r') queue_read(p, ev->channel + 6, ev->data, (size_t)ev->datalen);
        lcm_eventlog_free_event(ev);
    }
    p->next = ev;
    if (p->replay_out) {
        p->outputs = lcm_eventlog_create(p->replay_out, "w");
        if (!p->outputs) {
            snprintf(err, errlen, "%s: cannot write the replay's outputs: %s", p->replay_out, strerror(errno));
            return -1;
        }
    }
    return 0;
}

static void run_timer(auv_proc *p, int id);


/* Replay: a journal's own events (@timer, @dev, @read, @end), at their time. */
static void on_journal_event(auv_proc *p, const char *channel, const lcm_recv_buf_t *rbuf)
{
    const uint8_t *data = rbuf->data;
    if (!strcmp(channel, "@timer")) {
        if (rbuf->data_size == 4) run_timer(p, (int)(int32_t)auv_framing_u32be(data));
    } else if (!strcmp(channel, "@end")) {
        auv_proc_stop(p, 0);
    } else if (!strncmp(channel, "@read/", 6)) {
        queue_read(p, channel + 6, data, rbuf->data_size); /* the reader takes it when it reads */
    } else if (!strncmp(channel, "@dev/", 5)) {
        device *d = find_device(p, channel + 5);
        if (!d)
            auv_warn(channel, "the replay has input for a device this process did not open: ignored");
        else if (d->fn)
            d->fn(p, data, rbuf->data_size, d->user);
    }
}

/* ---------------------------------------------------------------- LCM, wrapped
 * Every program linking lib/proc is linked with --wrap=lcm_subscribe,
 * --wrap=lcm_unsubscribe and --wrap=lcm_publish (the Makefile's LDLIBS), so that
 * the generated auv_*_subscribe and _publish go through here: a message handled is
 * journaled (live) or handled at its journaled time (replay), and a replay's
 * publications go to its outputs instead of the bus. Other lcm_t (not a process's)
 * pass straight through. */
lcm_subscription_t *__real_lcm_subscribe(lcm_t *lcm, const char *channel, lcm_msg_handler_t handler, void *user);
int __real_lcm_unsubscribe(lcm_t *lcm, lcm_subscription_t *sub);
int __real_lcm_publish(lcm_t *lcm, const char *channel, const void *data, unsigned int len);
lcm_subscription_t *__wrap_lcm_subscribe(lcm_t *lcm, const char *channel, lcm_msg_handler_t handler, void *user);
int __wrap_lcm_unsubscribe(lcm_t *lcm, lcm_subscription_t *sub);
int __wrap_lcm_publish(lcm_t *lcm, const char *channel, const void *data, unsigned int len);

typedef struct {
    auv_proc *p;
    lcm_msg_handler_t handler;
    void *user;
    lcm_subscription_t *sub;
    regex_t channel; /* as LCM matches it: the whole name */
} wrapped_sub;

static wrapped_sub *g_subs[MAX_SUBS];

static void on_wrapped(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    wrapped_sub *w = user;
    auv_proc *p = w->p;
    w->handler(rbuf, channel, w->user);
    if (p->journal && p->journaled_gen != p->handle_gen) {
        p->journaled_gen = p->handle_gen;
        /* 64 bits of checksum: an hour holds 10^5 messages of a channel, where 32
         * bits alone would give two of them the same reference. */
        uint8_t ref[12];
        auv_framing_put_u32be(ref, (uint32_t)crc32(0L, rbuf->data, rbuf->data_size));
        auv_framing_put_u32be(ref + 4, (uint32_t)adler32(1L, rbuf->data, rbuf->data_size));
        auv_framing_put_u32be(ref + 8, rbuf->data_size);
        journal_prefixed(p, "@lcm/", channel, ref, sizeof ref);
    }
}

lcm_subscription_t *__wrap_lcm_subscribe(lcm_t *lcm, const char *channel, lcm_msg_handler_t handler, void *user)
{
    auv_proc *p = proc_of(lcm);
    if (!p) return __real_lcm_subscribe(lcm, channel, handler, user);
    for (int i = 0; i < MAX_SUBS; i++) {
        if (g_subs[i]) continue;
        wrapped_sub *w = malloc(sizeof *w);
        if (!w) return NULL;
        *w = (wrapped_sub){.p = p, .handler = handler, .user = user};
        char re[300];
        snprintf(re, sizeof re, "^(%s)$", channel);
        if (regcomp(&w->channel, re, REG_EXTENDED | REG_NOSUB)) {
            free(w);
            return NULL;
        }
        w->sub = __real_lcm_subscribe(lcm, channel, on_wrapped, w);
        if (!w->sub) {
            regfree(&w->channel);
            free(w);
            return NULL;
        }
        g_subs[i] = w;
        return w->sub;
    }
    auv_error(channel, "more than %d subscriptions: this one is not journaled", MAX_SUBS);
    return __real_lcm_subscribe(lcm, channel, handler, user);
}

int __wrap_lcm_unsubscribe(lcm_t *lcm, lcm_subscription_t *sub)
{
    for (int i = 0; i < MAX_SUBS; i++) {
        if (g_subs[i] && g_subs[i]->sub == sub) {
            regfree(&g_subs[i]->channel);
            free(g_subs[i]);
            g_subs[i] = NULL;
            break;
        }
    }
    return __real_lcm_unsubscribe(lcm, sub);
}

/* Replay: the next event of the input, at its time, to the journal's own handling or
 * to the process's subscriptions. 1 at the end of the input or when stopping. */
static int replay_step(auv_proc *p)
{
    lcm_eventlog_event_t *ev = p->next ? p->next : lcm_eventlog_read_next_event(p->input);
    p->next = NULL;
    if (!ev) {
        auv_info("end of the replay's input");
        return 1;
    }
    auv_clock_observe(ev->timestamp);
    auv_clock_hold(ev->timestamp);
    lcm_recv_buf_t rbuf = {.data = ev->data, .data_size = (uint32_t)ev->datalen, .recv_utime = ev->timestamp,
                           .lcm = p->lcm};
    if (ev->channel[0] == '@') {
        on_journal_event(p, ev->channel, &rbuf);
    } else {
        for (int i = 0; i < MAX_SUBS && !p->stop; i++) {
            wrapped_sub *w = g_subs[i];
            if (w && w->p == p && !regexec(&w->channel, ev->channel, 0, NULL, 0))
                w->handler(&rbuf, ev->channel, w->user);
        }
    }
    auv_clock_release();
    lcm_eventlog_free_event(ev);
    return p->stop || g_signalled;
}

int __wrap_lcm_publish(lcm_t *lcm, const char *channel, const void *data, unsigned int len)
{
    auv_proc *p = proc_of(lcm);
    if (!p || !p->replay_in) return __real_lcm_publish(lcm, channel, data, len);
    if (p->outputs && journal_event(p->outputs, channel, data, len, auv_clock_now()))
        auv_error(p->replay_out, "cannot write the replay's outputs: %s", strerror(errno));
    return 0;
}

static void usage(const auv_proc_spec *spec, FILE *out)
{
    fprintf(out,
            "usage: auv-%s [options]%s\n%s\n\n"
            "  --config FILE          the configuration (evaluated by the script engine)\n"
            "  --set SECTION.KEY=EXPR override a configuration value (repeatable)\n"
            "  --lcm-url URL          LCM provider (default $LCM_DEFAULT_URL, else udpm ttl=0)\n"
            "  --name NAME            process name for logs, heartbeat and config section (default %s)\n"
            "  --replay-in FILE       replay: the input made from this process's journal (script/auv-replay)\n"
            "  --replay-out FILE      replay: write what the process publishes to FILE (an LCM log)\n"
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
                         !strcmp(a, "--name") || !strcmp(a, "--replay-in") || !strcmp(a, "--replay-out");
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
        else if (!strcmp(a, "--replay-in")) p->replay_in = argv[++i];
        else if (!strcmp(a, "--replay-out")) p->replay_out = argv[++i];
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
    /* Everything the process does until its loop runs is of one instant: its start. */
    auv_clock_hold(auv_clock_now());
    char replay_url[1100];
    if (p->replay_in) {
        if (start_replay(p, err, sizeof err)) {
            fprintf(stderr, "auv-%s: %s\n", p->name, err);
            *status = 66;
            goto fail;
        }
        /* The input is read here (replay_step); LCM is a bus of this process alone. */
        snprintf(replay_url, sizeof replay_url, "memq://");
        lcm_url = replay_url;
    }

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
    snprintf(p->lcm_url, sizeof p->lcm_url, "%s", lcm_url);
    char url_buf[1300];
    lcm_url = with_recv_buf(lcm_url, url_buf, sizeof url_buf);
    p->lcm = lcm_create(lcm_url);
    if (!p->lcm) {
        auv_error(lcm_url, "cannot start LCM (is there a multicast route? make deps adds one)");
        *status = 69;
        goto fail;
    }
    p->log_input = (!strncmp(lcm_url, "file://", 7) && !strstr(lcm_url, "mode=w")) || p->replay_in;
    if (!p->log_input) auv_log_set_lcm(p->lcm);
    for (int i = 0; i < MAX_PROCS; i++) {
        if (!g_procs[i]) {
            g_procs[i] = p;
            break;
        }
    }
    if (!p->replay_in && !spec->no_journal)
        open_journal(p, argc, argv);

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
    for (int i = 0; i < MAX_PROCS; i++)
        if (g_procs[i] == p) g_procs[i] = NULL;
    if (p->journal) lcm_eventlog_destroy(p->journal);
    if (p->outputs) lcm_eventlog_destroy(p->outputs);
    if (p->next) lcm_eventlog_free_event(p->next);
    if (p->input) lcm_eventlog_destroy(p->input);
    for (int i = 0; i < p->n_devices; i++)
        for (int j = 0; j < p->devices[i].n_reads; j++) free(p->devices[i].reads[j]);
    if (p->frames_lcm) lcm_destroy(p->frames_lcm);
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

int auv_proc_frames_url(const char *url, char *out, size_t n)
{
    const char *env = getenv("AUV_FRAMES_URL");
    if (env && *env) {
        snprintf(out, n, "%s", env);
        return strcmp(env, url) != 0;
    }
    if (strncmp(url, "udpm://", 7) != 0) return 0; /* a log file, memq: one provider carries all */
    /* udpm://GROUP:PORT?OPTIONS -> udpm://GROUP:PORT+1?OPTIONS (LCM's defaults where left out) */
    const char *host = url + 7, *query = strchr(host, '?');
    size_t host_len = query ? (size_t)(query - host) : strlen(host);
    const char *colon = memchr(host, ':', host_len);
    size_t group_len = colon ? (size_t)(colon - host) : host_len;
    long port = colon ? strtol(colon + 1, NULL, 10) : 7667;
    if (port <= 0 || port >= 65535) port = 7667;
    snprintf(out, n, "udpm://%.*s:%ld%s", (int)group_len, group_len ? host : "239.255.76.67", port + 1,
             query ? query : "");
    return 1;
}

/* The frames' group is read like the main one: one dispatch, at its instant. */
static void on_frames_readable(auv_proc *p, int fd, short revents, void *user)
{
    (void)fd;
    (void)revents;
    (void)user;
    p->handle_gen++;
    lcm_handle(p->frames_lcm);
}

lcm_t *auv_proc_frames_lcm(auv_proc *p)
{
    if (p->frames_lcm) return p->frames_lcm;
    char url[1200];
    /* A replay or a log read carries every channel on its one input. */
    if (p->log_input || !auv_proc_frames_url(p->lcm_url, url, sizeof url)) return p->lcm;
    char with_buf[1300];
    p->frames_lcm = lcm_create(with_recv_buf(url, with_buf, sizeof with_buf));
    if (!p->frames_lcm) {
        auv_error(url, "cannot join the frames' LCM group; frames go on the main one");
        return p->lcm;
    }
    if (auv_proc_watch_fd(p, lcm_get_fileno(p->frames_lcm), POLLIN, on_frames_readable, NULL) != 0) {
        auv_error(url, "no watch left for the frames' LCM group; frames go on the main one");
        lcm_destroy(p->frames_lcm);
        p->frames_lcm = NULL;
        return p->lcm;
    }
    auv_info("frames on %s", url);
    return p->frames_lcm;
}
auv_frame_event_t_subscription_t *auv_proc_subscribe_frames(auv_proc *p, const char *channel,
                                                             auv_frame_event_t_handler_t handler, void *user)
{
    auv_frame_event_t_subscription_t *s = auv_frame_event_t_subscribe(auv_proc_frames_lcm(p), channel, handler, user);
    if (s) auv_frame_event_t_subscription_set_queue_capacity(s, AUV_FRAMES_QUEUE_DEPTH);
    return s;
}
const char *auv_proc_name(const auv_proc *p) { return p->name; }
const char *auv_proc_replay_out(const auv_proc *p) { return p->replay_out; }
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
            auv_clock_hold(now);
            run_timer(p, i);
            auv_clock_release();
            if (!t->used) continue;
            now = auv_clock_now();
        }
        int64_t w = auv_clock_real_us(t->next - now);
        if (w < wait) wait = w;
    }
    return wait < 0 ? 0 : wait;
}

static void run_timer(auv_proc *p, int id)
{
    if (id < 0 || id >= MAX_TIMERS || !p->timers[id].used) {
        if (p->replay_in) auv_warn("@timer", "the journal runs timer %d, which this process does not have", id);
        return;
    }
    p->timers[id].fn(p, p->timers[id].user);
    uint8_t b[4];
    auv_framing_put_u32be(b, (uint32_t)id);
    journal(p, "@timer", b, sizeof b);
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
    if (p->replay_in) return replay_step(p);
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
    if (pfds[0].revents & POLLIN) {
        p->handle_gen++;
        auv_clock_hold(auv_clock_now());
        int rc = lcm_handle(p->lcm);
        auv_clock_release();
        if (rc != 0 && p->log_input) {
            auv_info("end of the log");
            return 1;
        }
    }
    for (int i = 0; i < n && !p->stop; i++) {
        if (!pfds[i + 1].revents) continue;
        /* Skip a watch removed by an earlier handler in this pass. */
        bool still = false;
        for (int j = 0; j < p->n_fds; j++) still |= p->fds[j].fd == watched[i].fd;
        if (!still) continue;
        auv_clock_hold(auv_clock_now());
        watched[i].fn(p, watched[i].fd, pfds[i + 1].revents, watched[i].user);
        auv_clock_release();
    }
    return p->stop || g_signalled;
}

static auv_proc_driver_fn g_driver;

void auv_proc_set_driver(auv_proc_driver_fn fn) { g_driver = fn; }

int auv_proc_step(auv_proc *p, int64_t max_wait_us)
{
    sigset_t unblocked;
    pthread_sigmask(SIG_SETMASK, NULL, &unblocked);
    /* As auv_proc_run does: the start's instant ends where the loop begins (a driver that
     * steps the loop itself would otherwise see the clock stand still, and no timer run). */
    auv_clock_release();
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
    auv_clock_release();
    if (g_driver) {
        int rc = g_driver(p);
        if (rc) p->exit_status = rc;
    } else {
        while (!run_pass(p, -1, &unblocked)) {
        }
    }
    /* What the process publishes on its way out is of the instant its loop ended. */
    if (!p->replay_in) auv_clock_hold(auv_clock_now());
    journal(p, "@end", "", 0);
    auv_proc_set_state(p, AUV_HEARTBEAT_T_STATE_STOPPING, "stopping");
    publish_heartbeat(p);
    if (g_signalled) auv_info("stopping on signal %d", (int)g_signalled);
    return p->exit_status;
}
