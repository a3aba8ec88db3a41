#include "serial/serial.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include "auv_heartbeat_t.h"
#include "clock/clock.h"
#include "log/log.h"

int serial_parse_framing(const char *t, serial_line *line)
{
    if (!t || strlen(t) != 3 || t[0] < '5' || t[0] > '8' || !strchr("NEO", t[1]) ||
        (t[2] != '1' && t[2] != '2'))
        return -1;
    line->data_bits = t[0] - '0';
    line->parity = t[1];
    line->stop_bits = t[2] - '0';
    return 0;
}

static speed_t baud_constant(int baud)
{
    switch (baud) {
    case 1200: return B1200;
    case 2400: return B2400;
    case 4800: return B4800;
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    default: return 0;
    }
}

int serial_configure(int fd, const serial_line *line)
{
    speed_t speed = baud_constant(line->baud);
    if (!speed) {
        errno = EINVAL;
        return -1;
    }
    struct termios tio;
    if (tcgetattr(fd, &tio) != 0)
        return -1;
    cfmakeraw(&tio);
    tio.c_cflag &= ~(tcflag_t)(CSIZE | PARENB | PARODD | CSTOPB | CRTSCTS);
    static const tcflag_t sizes[] = {CS5, CS6, CS7, CS8};
    tio.c_cflag |= sizes[line->data_bits - 5] | CLOCAL | CREAD;
    if (line->parity != 'N')
        tio.c_cflag |= PARENB | (line->parity == 'O' ? PARODD : 0);
    if (line->stop_bits == 2)
        tio.c_cflag |= CSTOPB;
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    if (cfsetispeed(&tio, speed) != 0 || cfsetospeed(&tio, speed) != 0)
        return -1;
    return tcsetattr(fd, TCSANOW, &tio);
}

/* ------------------------------------------------------------------ reader */

#define RETRY_TICK_US 100000
#define FAST_TICK_US 1000
#define FAST_RECORDS_PER_TICK 64
#define MAX_PACE_GAP_US 5000000

struct serial_reader {
    serial_reader_spec spec;
    auv_proc *p;
    char device[512], output[512];
    serial_line line;
    bool fast;
    double rate_hz;
    int fd, out_fd;
    bool is_tty, is_file, finished;
    auv_backoff backoff;
    int retry_timer, replay_timer;
    char last_error[256];
    /* paced replay: the next record, held until it is due */
    uint8_t *held;
    size_t held_len;
    bool have_held;
    int64_t held_time, last_time;
    int64_t last_reject_log, rejects_unlogged;
    int64_t last_garbage_log, garbage_unlogged; /* bytes skipped since the last report */
    int64_t *c_records, *c_bad_checksums, *c_bad_records, *c_garbage, *c_reopens, *c_open_failures;
    auv_framer framer; /* last: large */
};

static void close_device(serial_reader *r)
{
    if (r->fd >= 0) {
        auv_proc_unwatch_fd(r->p, r->fd);
        close(r->fd);
    }
    r->fd = -1;
}

/* Logs a device failure, once per distinct reason in a row, so a device that
 * stays missing does not flood the error log every few seconds. */
__attribute__((format(printf, 2, 3))) static void device_error(serial_reader *r, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (strcmp(msg, r->last_error) != 0) {
        auv_error(r->device, "%s", msg);
        snprintf(r->last_error, sizeof r->last_error, "%s", msg);
    } else {
        auv_debug("%s: %s (again)", r->device, msg);
    }
}

/* The device is gone: close it, forget partial input, retry after the backoff. */
static void lost(serial_reader *r, const char *why)
{
    device_error(r, "%s", why);
    close_device(r);
    auv_framer_reset(&r->framer);
    r->have_held = false;
    auv_backoff_failed(&r->backoff, auv_clock_now());
    auv_proc_set_state(r->p, AUV_HEARTBEAT_T_STATE_DEGRADED, "reconnecting");
}

static void record_raw(serial_reader *r, const uint8_t *data, size_t n)
{
    if (r->out_fd < 0)
        return;
    while (n > 0) {
        ssize_t w = write(r->out_fd, data, n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            auv_error(r->output, "recording stopped: %s", strerror(errno));
            close(r->out_fd);
            r->out_fd = -1;
            return;
        }
        data += w;
        n -= (size_t)w;
    }
}

#define REJECT_LOG_PERIOD_US 5000000

/* A rejection is logged at most once per REJECT_LOG_PERIOD_US, with how many
 * went unlogged in between, so a noisy line is visible in the error log
 * without flooding it. */
static void log_reject(serial_reader *r, const char *what)
{
    int64_t now = auv_clock_mono_us();
    if (r->last_reject_log && now - r->last_reject_log < REJECT_LOG_PERIOD_US) {
        r->rejects_unlogged++;
        return;
    }
    auv_warn(r->device, "%s (%lld more rejected since the last report; %lld bad checksums, %lld bad records in all)",
             what, (long long)r->rejects_unlogged, (long long)*r->c_bad_checksums,
             (long long)*r->c_bad_records);
    r->rejects_unlogged = 0;
    r->last_reject_log = now;
}

/* Bytes the framer skipped (noise on the line, a burst between records) are
 * reported too, at most once per REJECT_LOG_PERIOD_US with the count since. */
static void count_garbage(serial_reader *r, uint64_t bytes)
{
    if (!bytes)
        return;
    *r->c_garbage += (int64_t)bytes;
    r->garbage_unlogged += (int64_t)bytes;
    int64_t now = auv_clock_mono_us();
    if (r->last_garbage_log && now - r->last_garbage_log < REJECT_LOG_PERIOD_US)
        return;
    auv_warn(r->device, "%lld bytes of garbage skipped between records (%lld in all)", (long long)r->garbage_unlogged,
             (long long)*r->c_garbage);
    r->garbage_unlogged = 0;
    r->last_garbage_log = now;
}

void serial_reader_reject(serial_reader *r, const char *what)
{
    ++*r->c_bad_records;
    log_reject(r, what);
}

static void count(serial_reader *r, int status)
{
    if (status == AUV_FRAME_OK) {
        ++*r->c_records;
    } else if (status == AUV_FRAME_BAD_CHECKSUM) {
        ++*r->c_bad_checksums;
        log_reject(r, "a record with a bad checksum rejected");
    } else {
        serial_reader_reject(r, "a malformed record rejected");
    }
}

/* Reads what is there: -1 when the device is gone (handled), 0 at EOF of a file, else bytes. */
static ssize_t read_some(serial_reader *r)
{
    size_t space = auv_framer_space(&r->framer);
    ssize_t n = read(r->fd, auv_framer_tail(&r->framer), space);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)
            return 1;
        char why[128];
        snprintf(why, sizeof why, "read failed: %s", strerror(errno));
        lost(r, why);
        return -1;
    }
    if (n == 0) {
        if (r->is_file)
            return 0;
        lost(r, "end of file: the device went away");
        return -1;
    }
    record_raw(r, auv_framer_tail(&r->framer), (size_t)n);
    /* A live line's bytes drive the process: journaled (a recording is its own journal). */
    if (!r->is_file)
        auv_proc_device_input(r->p, r->spec.section, auv_framer_tail(&r->framer), (size_t)n);
    auv_framer_push(&r->framer, (size_t)n);
    return n;
}

/* Live input: every record as soon as it is framed. */
static void drain(serial_reader *r)
{
    const uint8_t *rec;
    size_t len;
    int st;
    uint64_t garbage = r->framer.garbage_bytes;
    while ((st = auv_framer_next(&r->framer, &rec, &len)) != AUV_FRAME_NEED_MORE) {
        count(r, st);
        r->spec.on_record(r->spec.user, st, rec, len);
    }
    count_garbage(r, r->framer.garbage_bytes - garbage);
}

/* Replay of a journal: the line's bytes as they were read, in the same pieces. */
static void on_replayed_input(auv_proc *p, const void *data, size_t len, void *user)
{
    (void)p;
    serial_reader *r = user;
    const uint8_t *d = data;
    while (len > 0) {
        size_t space = auv_framer_space(&r->framer), n = len < space ? len : space;
        memcpy(auv_framer_tail(&r->framer), d, n);
        auv_framer_push(&r->framer, n);
        drain(r);
        d += n;
        len -= n;
    }
}

static void on_readable(auv_proc *p, int fd, short revents, void *user)
{
    (void)p;
    (void)fd;
    serial_reader *r = user;
    if (revents & (POLLERR | POLLNVAL)) {
        lost(r, "the device reported an error");
        return;
    }
    if (read_some(r) < 0)
        return;
    drain(r);
}

/* Replay: the next OK record into `held` (rejections are delivered on the way).
 * False at the end of the file. */
static bool frame_next(serial_reader *r)
{
    for (;;) {
        const uint8_t *rec;
        size_t len;
        uint64_t garbage = r->framer.garbage_bytes;
        int st = auv_framer_next(&r->framer, &rec, &len);
        count_garbage(r, r->framer.garbage_bytes - garbage);
        if (st == AUV_FRAME_OK) {
            memcpy(r->held, rec, len);
            r->held_len = len;
            r->have_held = true;
            r->held_time = r->spec.record_time ? r->spec.record_time(r->spec.user, rec, len) : -1;
            return true;
        }
        if (st != AUV_FRAME_NEED_MORE) {
            count(r, st);
            r->spec.on_record(r->spec.user, st, rec, len);
            continue;
        }
        ssize_t n = read_some(r);
        if (n < 0)
            return false;
        if (n == 0)
            return false;
    }
}

static void deliver_held(serial_reader *r)
{
    r->have_held = false;
    count(r, AUV_FRAME_OK);
    r->spec.on_record(r->spec.user, AUV_FRAME_OK, r->held, r->held_len);
}

static void replay_finished(serial_reader *r)
{
    if (r->finished)
        return;
    r->finished = true;
    auv_info("%s: end of the recording (%lld records)", r->device, (long long)*r->c_records);
    auv_proc_set_state(r->p, AUV_HEARTBEAT_T_STATE_DEGRADED, "replay finished");
    if (r->replay_timer >= 0)
        auv_proc_remove_timer(r->p, r->replay_timer);
    r->replay_timer = -1;
}

static void on_replay_tick(auv_proc *p, void *user)
{
    serial_reader *r = user;
    if (r->fd < 0 || r->finished)
        return;
    if (r->fast) {
        for (int i = 0; i < FAST_RECORDS_PER_TICK; i++) {
            if (!frame_next(r)) {
                replay_finished(r);
                return;
            }
            deliver_held(r);
        }
        return;
    }
    if (!r->have_held && !frame_next(r)) {
        replay_finished(r);
        return;
    }
    int64_t t = r->held_time;
    deliver_held(r);
    if (!frame_next(r)) {
        replay_finished(r);
        return;
    }
    /* The gap to the next record as recorded, else the nominal rate. */
    int64_t gap = (int64_t)(1e6 / r->rate_hz);
    if (t >= 0 && r->held_time >= 0 && r->held_time >= t && r->held_time - t <= MAX_PACE_GAP_US)
        gap = r->held_time - t > 0 ? r->held_time - t : 1000;
    auv_proc_set_timer_period(p, r->replay_timer, gap);
}

static void try_open(serial_reader *r)
{
    int fd = open(r->device, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0 && (errno == EACCES || errno == EROFS))
        fd = open(r->device, O_RDONLY | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        device_error(r, "cannot open: %s", strerror(errno));
        auv_backoff_failed(&r->backoff, auv_clock_now());
        ++*r->c_open_failures;
        auv_proc_set_state(r->p, AUV_HEARTBEAT_T_STATE_DEGRADED, "no device");
        return;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || S_ISDIR(st.st_mode)) {
        device_error(r, "cannot read: %s", S_ISDIR(st.st_mode) ? "a directory, not a device" : strerror(errno));
        close(fd);
        auv_backoff_failed(&r->backoff, auv_clock_now());
        ++*r->c_open_failures;
        return;
    }
    r->is_tty = isatty(fd);
    r->is_file = S_ISREG(st.st_mode);
    if (r->is_tty && serial_configure(fd, &r->line) != 0) {
        device_error(r, "cannot set the line: %s", strerror(errno));
        close(fd);
        auv_backoff_failed(&r->backoff, auv_clock_now());
        return;
    }
    if (r->is_file) {
        /* A recording: read on the replay timer, not on readiness. */
        int flags = fcntl(fd, F_GETFL);
        fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
    }
    r->fd = fd;
    if (r->backoff.failures > 0)
        ++*r->c_reopens;
    auv_backoff_reset(&r->backoff);
    r->last_error[0] = 0;
    auv_info("%s: opened (%s%s)", r->device,
             r->is_tty ? "terminal" : r->is_file ? "recording, replay " : "stream",
             r->is_file ? (r->fast ? "as fast as possible" : "at the recorded pace") : "");
    auv_proc_set_state(r->p, AUV_HEARTBEAT_T_STATE_OK, "ok");
    if (r->is_file) {
        r->replay_timer = auv_proc_add_timer(r->p, r->fast ? FAST_TICK_US : 1000, on_replay_tick, r);
    } else if (auv_proc_watch_fd(r->p, fd, POLLIN, on_readable, r) != 0) {
        lost(r, "too many descriptors watched");
        return;
    }
    if (r->spec.on_open)
        r->spec.on_open(r->spec.user, r);
}

static void on_retry_tick(auv_proc *p, void *user)
{
    (void)p;
    serial_reader *r = user;
    if (auv_proc_replaying(p))
        return;
    if (r->fd < 0 && !r->finished && auv_backoff_due(&r->backoff, auv_clock_now()))
        try_open(r);
}

static char *key(const serial_reader_spec *s, const char *name, char *buf, size_t len)
{
    snprintf(buf, len, "%s.%s", s->section, name);
    return buf;
}

serial_reader *serial_reader_start(auv_proc *p, const serial_reader_spec *spec)
{
    char k[128];
    const char *device = auv_proc_string(p, key(spec, "device", k, sizeof k), NULL);
    if (!device || !*device) {
        auv_error(spec->section, "%s.device is not configured: nothing to read", spec->section);
        return NULL;
    }
    serial_reader *r = calloc(1, sizeof *r);
    if (!r || !(r->held = malloc(AUV_FRAME_BUFFER))) {
        free(r);
        auv_error(spec->section, "out of memory");
        return NULL;
    }
    r->spec = *spec;
    r->p = p;
    r->fd = r->out_fd = -1;
    r->replay_timer = -1;
    snprintf(r->device, sizeof r->device, "%s", device);
    auv_framer_init(&r->framer, spec->find);
    r->line.baud = (int)auv_proc_real(p, key(spec, "baud", k, sizeof k), spec->default_baud);
    const char *framing = auv_proc_string(p, key(spec, "framing", k, sizeof k), "8N1");
    if (serial_parse_framing(framing, &r->line) != 0 || !baud_constant(r->line.baud)) {
        auv_error(spec->section, "%s.baud %d / %s.framing \"%s\": not a serial line setting",
                  spec->section, r->line.baud, spec->section, framing);
        serial_reader_free(r);
        return NULL;
    }
    const char *replay = auv_proc_string(p, key(spec, "replay", k, sizeof k), "paced");
    r->fast = strcmp(replay, "fast") == 0;
    r->rate_hz = auv_proc_real(p, key(spec, "replay_rate", k, sizeof k), spec->default_rate_hz);
    if (!(r->rate_hz > 0.0))
        r->rate_hz = spec->default_rate_hz > 0.0 ? spec->default_rate_hz : 1.0;
    const char *output = auv_proc_string(p, key(spec, "output", k, sizeof k), "");
    if (output && *output && !auv_proc_replaying(p)) {
        snprintf(r->output, sizeof r->output, "%s", output);
        r->out_fd = open(output, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
        if (r->out_fd < 0)
            auv_error(output, "cannot record raw input: %s", strerror(errno));
        else
            auv_info("%s: recording raw input to %s", r->device, output);
    }
    r->c_records = auv_proc_counter(p, "records");
    r->c_bad_checksums = auv_proc_counter(p, "bad_checksums");
    r->c_bad_records = auv_proc_counter(p, "bad_records");
    r->c_garbage = auv_proc_counter(p, "garbage_bytes");
    r->c_reopens = auv_proc_counter(p, "reopens");
    r->c_open_failures = auv_proc_counter(p, "open_failures");
    auv_backoff_init(&r->backoff, 500000, 10000000);
    r->retry_timer = auv_proc_add_timer(p, RETRY_TICK_US, on_retry_tick, r);
    if (auv_proc_replaying(p)) {
        /* The journal holds what the line gave: the device is not opened. */
        auv_proc_replay_device(p, spec->section, on_replayed_input, r);
        auv_info("%s: replaying its input from the journal", r->device);
        return r;
    }
    try_open(r);
    return r;
}

void serial_reader_free(serial_reader *r)
{
    if (!r)
        return;
    close_device(r);
    if (r->out_fd >= 0)
        close(r->out_fd);
    if (r->p && r->retry_timer >= 0)
        auv_proc_remove_timer(r->p, r->retry_timer);
    if (r->p && r->replay_timer >= 0)
        auv_proc_remove_timer(r->p, r->replay_timer);
    free(r->held);
    free(r);
}

int serial_reader_send(serial_reader *r, const void *data, size_t len)
{
    if (r->fd < 0 || !r->is_tty)
        return -1;
    const uint8_t *d = data;
    while (len > 0) {
        ssize_t w = write(r->fd, d, len);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            device_error(r, "write failed: %s", strerror(errno));
            return -1;
        }
        d += w;
        len -= (size_t)w;
    }
    return 0;
}

const char *serial_reader_device(const serial_reader *r) { return r->device; }
bool serial_reader_is_terminal(const serial_reader *r) { return r->fd >= 0 && r->is_tty; }
bool serial_reader_is_open(const serial_reader *r) { return r->fd >= 0; }
bool serial_reader_is_recording(const serial_reader *r) { return r->is_file; }
bool serial_reader_finished(const serial_reader *r) { return r->finished; }
const auv_framer *serial_reader_framer(const serial_reader *r) { return &r->framer; }
