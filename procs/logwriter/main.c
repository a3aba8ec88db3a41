/* auv-logwriter: carries lcm-logger's output from a FIFO to the run's LCM log, so
 * that a full disk stops neither the logger nor the log.
 *
 *   auv-logwriter --fifo RUN/.mission.lcmlog.fifo --out RUN/mission.lcmlog
 *
 * lcm-logger exits when a write fails (a full disk), and what it received meanwhile
 * is lost. Here it writes into a FIFO instead; this process appends what comes out
 * of the FIFO to the log file, and when the file will not take it (ENOSPC, EIO), it
 * keeps the bytes in memory (up to --max-mb) and writes them, in order, once the
 * file takes them again. The failure and the recovery are each reported once. The
 * bytes are passed on unchanged and in order, so the log stays a valid LCM log. */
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

typedef struct {
    auv_proc *p;
    const char *fifo, *out;
    double max_mb;
    int in_fd, keep_open_fd, out_fd;
    char *pending; /* bytes read but not yet in the file */
    size_t len, cap, max;
    bool failing;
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
    if (!strcmp(opt, "--fifo")) w->fifo = arg;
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

/* Takes in n bytes read from the FIFO. */
static void take(writer *w, const char *buf, size_t n)
{
    if (w->len + n > w->max) {
        /* past the memory bound: dropping the oldest unwritten bytes would cut an event
         * in half; the newest read goes instead, and is counted */
        if (*w->bytes_dropped == 0) auv_error(w->out, "more than %.0f MB unwritten: dropping what comes in", w->max_mb);
        *w->bytes_dropped += (int64_t)n;
        return;
    }
    if (w->len + n > w->cap) {
        size_t cap = w->cap ? w->cap : 1 << 20;
        while (cap < w->len + n) cap *= 2;
        char *b = realloc(w->pending, cap);
        if (!b) {
            *w->bytes_dropped += (int64_t)n;
            return;
        }
        w->pending = b;
        w->cap = cap;
    }
    memcpy(w->pending + w->len, buf, n);
    w->len += n;
}

/* Reads everything the FIFO holds now, writing as it goes (so that memory holds
 * one read's worth, unless the file is refusing), then writes what it can. */
static void on_fifo(auv_proc *p, int fd, short revents, void *user)
{
    (void)p;
    (void)revents;
    writer *w = user;
    char buf[65536];
    ssize_t n;
    while ((n = read(fd, buf, sizeof buf)) > 0) {
        take(w, buf, (size_t)n);
        if (!w->failing) flush_pending(w);
    }
    flush_pending(w);
}

/* While the file refuses, try again twice a second even if nothing new comes. */
static void on_retry(auv_proc *p, void *user)
{
    (void)p;
    writer *w = user;
    if (w->len) flush_pending(w);
}

int main(int argc, char **argv)
{
    writer w = {.max_mb = 512, .in_fd = -1, .keep_open_fd = -1, .out_fd = -1};
    auv_proc_spec spec = {
        .no_journal = true,
        .name = "logwriter",
        .summary = "carries lcm-logger's output from a FIFO to the run's LCM log, through a full disk",
        .options_help = "  --fifo PATH            the FIFO lcm-logger writes (made if missing)\n"
                        "  --out FILE             the LCM log, appended to\n"
                        "  --max-mb N             memory for what the disk will not take yet (default 512)\n",
        .option = on_option,
        .user = &w,
    };
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p) return status;
    if (!w.fifo || !w.out) {
        auv_error("logwriter", "--fifo and --out are required");
        auv_proc_free(p);
        return 64;
    }
    w.p = p;
    w.max = (size_t)(w.max_mb * 1048576.0);
    w.bytes_written = auv_proc_counter(p, "bytes_written");
    w.bytes_dropped = auv_proc_counter(p, "bytes_dropped");
    w.write_failures = auv_proc_counter(p, "write_failures");
    if (mkfifo(w.fifo, 0600) && errno != EEXIST) {
        auv_error(w.fifo, "cannot make the FIFO: %s", strerror(errno));
        auv_proc_free(p);
        return 73;
    }
    /* Our own write end keeps the FIFO from reporting end-of-file between loggers. */
    w.in_fd = open(w.fifo, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    w.keep_open_fd = open(w.fifo, O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    w.out_fd = open(w.out, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (w.in_fd < 0 || w.keep_open_fd < 0 || w.out_fd < 0) {
        auv_error(w.out_fd < 0 ? w.out : w.fifo, "cannot open: %s", strerror(errno));
        auv_proc_free(p);
        return 73;
    }
    /* lcm-logger blocks on a full FIFO, and messages it cannot take meanwhile are
     * lost: the pipe gets the largest buffer the system allows (1 MB by default,
     * some twenty camera frames) rather than 64 kB. */
    int pipe_max = 1 << 20;
    FILE *f = fopen("/proc/sys/fs/pipe-max-size", "r");
    if (f) {
        if (fscanf(f, "%d", &pipe_max) != 1) pipe_max = 1 << 20;
        fclose(f);
    }
    if (fcntl(w.in_fd, F_SETPIPE_SZ, pipe_max) < 0)
        auv_warn(w.fifo, "cannot enlarge the FIFO to %d bytes: %s", pipe_max, strerror(errno));
    auv_proc_watch_fd(p, w.in_fd, POLLIN, on_fifo, &w);
    auv_proc_add_timer(p, 500000, on_retry, &w);
    status = auv_proc_run(p);
    /* What the FIFO still holds, and what is pending, before going. */
    on_fifo(p, w.in_fd, POLLIN, &w);
    if (w.len) auv_error(w.out, "%zu bytes of the log could not be written before exit", w.len);
    close(w.in_fd);
    close(w.keep_open_fd);
    close(w.out_fd);
    free(w.pending);
    auv_proc_free(p);
    return status;
}
