/* The serial reader: its configuration, reading the device into the protocol's
 * framer, the records to the process, and the counts and reports of what was
 * rejected. Opening and reopening are in serial_reopen.c, replay in
 * serial_replay.c, the line in serial_line.c, recording in serial_record.c. */
#include "serial/serial_private.h"

#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "clock/clock.h"
#include "log/log.h"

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
void serial_reader_count_garbage(serial_reader *r, uint64_t bytes)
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

void serial_reader_count(serial_reader *r, int status)
{
    if (status == AUV_FRAMING_OK) {
        ++*r->c_records;
    } else if (status == AUV_FRAMING_BAD_CHECKSUM) {
        ++*r->c_bad_checksums;
        log_reject(r, "a record with a bad checksum rejected");
    } else {
        serial_reader_reject(r, "a malformed record rejected");
    }
}

ssize_t serial_reader_read(serial_reader *r)
{
    size_t space = auv_framer_space(&r->framer);
    ssize_t n = read(r->fd, auv_framer_tail(&r->framer), space);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)
            return 1;
        char why[128];
        snprintf(why, sizeof why, "read failed: %s", strerror(errno));
        serial_reader_lost(r, why);
        return -1;
    }
    if (n == 0) {
        if (r->is_file)
            return 0;
        serial_reader_lost(r, "end of file: the device went away");
        return -1;
    }
    if (serial_recorder_write(&r->recorder, auv_framer_tail(&r->framer), (size_t)n) != 0)
        auv_error(r->recorder.path, "recording stopped: %s", strerror(errno));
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
    while ((st = auv_framer_next(&r->framer, &rec, &len)) != AUV_FRAMING_NEED_MORE) {
        serial_reader_count(r, st);
        r->spec.on_record(r->spec.user, st, rec, len);
    }
    serial_reader_count_garbage(r, r->framer.garbage_bytes - garbage);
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
        serial_reader_lost(r, "the device reported an error");
        return;
    }
    if (serial_reader_read(r) < 0)
        return;
    drain(r);
}

int serial_reader_watch(serial_reader *r) { return auv_proc_watch_fd(r->p, r->fd, POLLIN, on_readable, r); }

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
    if (!r || !(r->held = malloc(AUV_FRAMING_BUFFER))) {
        free(r);
        auv_error(spec->section, "out of memory");
        return NULL;
    }
    r->spec = *spec;
    r->p = p;
    r->fd = r->recorder.fd = -1;
    r->replay_timer = -1;
    snprintf(r->device, sizeof r->device, "%s", device);
    auv_framer_init(&r->framer, spec->find);
    r->line.baud = (int)auv_proc_real(p, key(spec, "baud", k, sizeof k), spec->default_baud);
    const char *framing = auv_proc_string(p, key(spec, "framing", k, sizeof k), "8N1");
    if (serial_parse_framing(framing, &r->line) != 0 || !serial_baud_supported(r->line.baud)) {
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
        if (serial_recorder_open(&r->recorder, output) != 0)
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
    serial_reopen_init(&r->reopen, 500000, 10000000);
    r->retry_timer = auv_proc_add_timer(p, RETRY_TICK_US, serial_reader_on_retry_tick, r);
    if (auv_proc_replaying(p)) {
        /* The journal holds what the line gave: the device is not opened. */
        auv_proc_replay_device(p, spec->section, on_replayed_input, r);
        auv_info("%s: replaying its input from the journal", r->device);
        return r;
    }
    serial_reader_try_open(r);
    return r;
}

void serial_reader_free(serial_reader *r)
{
    if (!r)
        return;
    serial_reader_close_device(r);
    serial_recorder_close(&r->recorder);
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
            serial_reader_device_error(r, "write failed: %s", strerror(errno));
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
