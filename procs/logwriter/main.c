/* auv-logwriter: carries lcm-logger's output from FIFOs to the run's LCM log, so
 * that a full disk stops neither the logger nor the log, and the run's two LCM groups
 * (the main one and the camera frames', docs/running.md) make one log.
 *
 *   auv-logwriter --fifo RUN/.mission.lcmlog.fifo [--fifo RUN/.frames.lcmlog.fifo] --out RUN/mission.lcmlog
 *
 * lcm-logger exits when a write fails (a full disk), and what it received meanwhile
 * is lost. Here each logger writes into a FIFO instead; this process appends what comes
 * out of the FIFOs to the log file, whole events at a time in the order of the loggers'
 * receive times (merge(): each FIFO's own order kept, the events renumbered as written),
 * and when the file will not take it (ENOSPC, EIO), it keeps the events in memory (up
 * to --max-mb) and writes them, in order, once the file takes them again. The failure
 * and the recovery are each reported once. Channels and payloads pass unchanged, so the
 * log stays a valid LCM log. */
#include "clock/clock.h"
#include "framing/framing.h"
#include "log/log.h"
#include "proc/proc.h"

#include <auv_heartbeat_t.h>

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define MAX_FIFOS 4
#define EVENT_HEADER 28 /* sync word, event number, timestamp, channel and data lengths */
#define EVENT_SYNC 0xEDA1DA01u
#define MAX_EVENT (64u << 20)

struct writer;

/* One logger's FIFO, and the part of an event read from it so far. */
typedef struct {
    struct writer *w;
    const char *path;
    int in_fd, keep_open_fd;
    char *part;
    size_t part_len, part_cap;
    size_t head; /* where the events not yet queued begin */
    bool lost_sync; /* reported once */
} fifo_in;

typedef struct writer {
    auv_proc *p;
    const char *out;
    fifo_in fifos[MAX_FIFOS];
    int n_fifos;
    double max_mb;
    int out_fd;
    char *pending; /* whole events not yet in the file */
    size_t len, cap, max;
    bool failing;
    int64_t next_event;
    int64_t *bytes_written, *bytes_dropped, *write_failures;
} writer;

static int on_option(void *user, const char *opt, const char *arg)
{
    writer *w = user;
    if (strcmp(opt, "--fifo") && strcmp(opt, "--out") && strcmp(opt, "--max-mb")) return 0;
    if (!arg) {
        fprintf(stderr, "auv-logwriter: %s needs a value\n", opt);
        return -1;
    }
    if (!strcmp(opt, "--fifo")) {
        if (w->n_fifos == MAX_FIFOS) {
            fprintf(stderr, "auv-logwriter: at most %d --fifo\n", MAX_FIFOS);
            return -1;
        }
        w->fifos[w->n_fifos++] = (fifo_in){.w = w, .path = arg, .in_fd = -1, .keep_open_fd = -1};
    }
    else if (!strcmp(opt, "--out")) w->out = arg;
    else w->max_mb = strtod(arg, NULL);
    return 2;
}

/* Writes what is pending; keeps the rest. */
static void flush_pending(writer *w)
{
    size_t done = 0;
    while (done < w->len) {
        ssize_t n = write(w->out_fd, w->pending + done, w->len - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            if (!w->failing) {
                w->failing = true;
                (*w->write_failures)++;
                auv_error(w->out, "%s; keeping the log in memory (up to %.0f MB) until it can be written",
                          n < 0 ? strerror(errno) : "no space", w->max_mb);
                auv_proc_set_state(w->p, AUV_HEARTBEAT_T_STATE_DEGRADED, "log file refuses writes");
            }
            break;
        }
        done += (size_t)n;
        *w->bytes_written += n;
    }
    memmove(w->pending, w->pending + done, w->len - done);
    w->len -= done;
    if (w->failing && w->len == 0) {
        w->failing = false;
        auv_proc_set_state(w->p, AUV_HEARTBEAT_T_STATE_OK, "ok");
        auv_info("%s: writing again, nothing lost", w->out);
    }
}

/* Appends n bytes to a buffer that grows by doubling (from first). 0, or -1 out of memory. */
static int append(char **data, size_t *len, size_t *cap, const char *buf, size_t n, size_t first)
{
    if (*len + n > *cap) {
        size_t c = *cap ? *cap : first;
        while (c < *len + n) c *= 2;
        char *b = realloc(*data, c);
        if (!b) return -1;
        *data = b;
        *cap = c;
    }
    memcpy(*data + *len, buf, n);
    *len += n;
    return 0;
}

/* Queues one whole event (n bytes) for the file. */
static void take(writer *w, const char *buf, size_t n)
{
    if (w->len + n > w->max) {
        /* past the memory bound: dropping the oldest unwritten bytes would cut an event
         * in half; the newest read goes instead, and is counted */
        if (*w->bytes_dropped == 0) auv_error(w->out, "more than %.0f MB unwritten: dropping what comes in", w->max_mb);
        *w->bytes_dropped += (int64_t)n;
        return;
    }
    size_t at = w->len;
    if (append(&w->pending, &w->len, &w->cap, buf, n, 1 << 20)) {
        *w->bytes_dropped += (int64_t)n;
        return;
    }
    /* the event's number: its place in this log (each logger numbers its own from 0) */
    auv_framing_put_u64be((uint8_t *)w->pending + at + 4, (uint64_t)w->next_event);
    w->next_event++;
}

/* The whole event at the head of what a FIFO gave (bytes that do not begin an event, never
 * from lcm-logger, skipped to the next sync word, said once a FIFO): 1 with its timestamp
 * and length, 0 if no whole event is there yet. */
static int head_event(fifo_in *f, int64_t *timestamp, size_t *whole)
{
    while (f->part_len - f->head >= EVENT_HEADER) {
        const uint8_t *e = (const uint8_t *)f->part + f->head;
        uint32_t channel_len = auv_framing_u32be(e + 20), data_len = auv_framing_u32be(e + 24);
        if (auv_framing_u32be(e) != EVENT_SYNC || channel_len > 256 || data_len > MAX_EVENT) {
            if (!f->lost_sync) auv_error(f->path, "bytes that are not an LCM event; skipped to the next one");
            f->lost_sync = true;
            f->head++;
            continue;
        }
        *whole = EVENT_HEADER + channel_len + data_len;
        *timestamp = (int64_t)auv_framing_u64be(e + 12);
        return f->part_len - f->head >= *whole;
    }
    return 0;
}

/* Queues the FIFOs' whole events for the file in the order of their timestamps (the
 * loggers' receive times): the earliest head goes once every FIFO has one to compare
 * with, or once it is HOLD_US old (the other logger is quiet, or has not flushed yet: the
 * supervisor starts them with --flush-interval=20 ms). all: everything there is (the end).
 * A run's log reads as one logger's would. What is held is in this process's memory: a
 * SIGKILL loses at most HOLD_US of the log, so it is kept short. */
#define HOLD_US 250000
/* lcm-logger flushes only when a message comes: a group gone quiet (a camera turned off)
 * kept its last frame in the logger's buffer until the next one, seconds later, and the
 * frame reached the log after ticks that named it. This process says something on the
 * frames' group ten times a second so that its logger flushes within the hold; the
 * sync's own events are not written. */
#define SYNC_CHANNEL "LOGWRITER_SYNC"
static void merge(writer *w, bool all)
{
    int64_t now = auv_clock_wall_us();
    for (;;) {
        fifo_in *best = NULL;
        int64_t best_t = 0, t;
        size_t best_n = 0, n;
        bool waiting = false; /* a FIFO with no whole event may still bring an earlier one */
        for (int i = 0; i < w->n_fifos; i++) {
            fifo_in *f = &w->fifos[i];
            if (!head_event(f, &t, &n)) {
                waiting = true;
            } else if (!best || t < best_t) {
                best = f, best_t = t, best_n = n;
            }
        }
        if (!best || (waiting && !all && best_t > now - HOLD_US)) break;
        const char *e = best->part + best->head;
        if (!(auv_framing_u32be((const uint8_t *)e + 20) == strlen(SYNC_CHANNEL) && !memcmp(e + EVENT_HEADER, SYNC_CHANNEL, strlen(SYNC_CHANNEL))))
            take(w, e, best_n);
        best->head += best_n;
    }
    for (int i = 0; i < w->n_fifos; i++) {
        fifo_in *f = &w->fifos[i];
        memmove(f->part, f->part + f->head, f->part_len - f->head);
        f->part_len -= f->head;
        f->head = 0;
    }
}

/* Reads everything the FIFO holds now, writing as it goes (so that memory holds
 * one read's worth, unless the file is refusing), then writes what it can. */
static void on_fifo(auv_proc *p, int fd, short revents, void *user)
{
    (void)p;
    (void)revents;
    fifo_in *f = user;
    writer *w = f->w;
    char buf[65536];
    ssize_t n;
    while ((n = read(fd, buf, sizeof buf)) > 0) {
        if (append(&f->part, &f->part_len, &f->part_cap, buf, (size_t)n, 1 << 16)) *w->bytes_dropped += n;
        merge(w, false);
        if (!w->failing) flush_pending(w);
    }
    flush_pending(w);
}

/* Ten times a second: the events held for the merge that are old enough, and, while the
 * file refuses, another try even if nothing new comes. */
static void on_timer(auv_proc *p, void *user)
{
    writer *w = user;
    if (w->n_fifos > 1) {
        uint8_t nothing = 0;
        lcm_publish(auv_proc_frames_lcm(p), SYNC_CHANNEL, &nothing, 1);
    }
    merge(w, false);
    if (w->len) flush_pending(w);
}

/* Makes and opens one FIFO, as large as the system allows. 0, or -1 after saying why. */
static int open_fifo(fifo_in *f)
{
    if (mkfifo(f->path, 0600) && errno != EEXIST) {
        auv_error(f->path, "cannot make the FIFO: %s", strerror(errno));
        return -1;
    }
    /* Our own write end keeps the FIFO from reporting end-of-file between loggers. */
    f->in_fd = open(f->path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    f->keep_open_fd = open(f->path, O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    if (f->in_fd < 0 || f->keep_open_fd < 0) {
        auv_error(f->path, "cannot open: %s", strerror(errno));
        return -1;
    }
    /* lcm-logger blocks on a full FIFO, and messages it cannot take meanwhile are
     * lost: the pipe gets the largest buffer the system allows (1 MB by default,
     * some twenty camera frames) rather than 64 kB. */
    int pipe_max = 1 << 20;
    FILE *mf = fopen("/proc/sys/fs/pipe-max-size", "r");
    if (mf) {
        if (fscanf(mf, "%d", &pipe_max) != 1) pipe_max = 1 << 20;
        fclose(mf);
    }
    if (fcntl(f->in_fd, F_SETPIPE_SZ, pipe_max) < 0)
        auv_warn(f->path, "cannot enlarge the FIFO to %d bytes: %s", pipe_max, strerror(errno));
    return 0;
}

int main(int argc, char **argv)
{
    writer w = {.max_mb = 512, .out_fd = -1};
    auv_proc_spec spec = {
        .no_journal = true,
        .name = "logwriter",
        .summary = "carries lcm-logger's output from FIFOs to the run's LCM log, through a full disk",
        .options_help = "  --fifo PATH            a FIFO an lcm-logger writes (made if missing; up to 4, merged)\n"
                        "  --out FILE             the LCM log, appended to\n"
                        "  --max-mb N             memory for what the disk will not take yet (default 512)\n",
        .option = on_option,
        .user = &w,
    };
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p) return status;
    if (!w.n_fifos || !w.out) {
        auv_error("logwriter", "--fifo and --out are required");
        auv_proc_free(p);
        return 64;
    }
    w.p = p;
    w.max = (size_t)(w.max_mb * 1048576.0);
    w.bytes_written = auv_proc_counter(p, "bytes_written");
    w.bytes_dropped = auv_proc_counter(p, "bytes_dropped");
    w.write_failures = auv_proc_counter(p, "write_failures");
    status = 0;
    for (int i = 0; i < w.n_fifos && !status; i++) status = open_fifo(&w.fifos[i]) ? 73 : 0;
    w.out_fd = open(w.out, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (w.out_fd < 0) auv_error(w.out, "cannot open: %s", strerror(errno));
    if (!status && w.out_fd >= 0) {
        for (int i = 0; i < w.n_fifos; i++) auv_proc_watch_fd(p, w.fifos[i].in_fd, POLLIN, on_fifo, &w.fifos[i]);
        auv_proc_add_timer(p, 100000, on_timer, &w);
        status = auv_proc_run(p);
        /* What the FIFOs still hold, and what is pending, before going. */
        for (int i = 0; i < w.n_fifos; i++) on_fifo(p, w.fifos[i].in_fd, POLLIN, &w.fifos[i]);
        merge(&w, true);
        flush_pending(&w);
        if (w.len) auv_error(w.out, "%zu bytes of the log could not be written before exit", w.len);
    } else {
        status = 73;
    }
    for (int i = 0; i < w.n_fifos; i++) {
        fifo_in *f = &w.fifos[i];
        if (f->part_len) auv_error(f->path, "%zu bytes of an unfinished event at exit", f->part_len);
        if (f->in_fd >= 0) close(f->in_fd);
        if (f->keep_open_fd >= 0) close(f->keep_open_fd);
        free(f->part);
    }
    if (w.out_fd >= 0) close(w.out_fd);
    free(w.pending);
    auv_proc_free(p);
    return status;
}
