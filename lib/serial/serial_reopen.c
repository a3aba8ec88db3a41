/* Reopening a device that failed: the backoff between attempts, and each reason
 * reported once while it stays the same (a device that stays missing must not
 * flood the error log every few seconds). */
#include "serial/serial_private.h"

#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include <auv_heartbeat_t.h>
#include "clock/clock.h"
#include "log/log.h"

void serial_reopen_init(serial_reopen *r, int64_t first_us, int64_t max_us)
{
    memset(r, 0, sizeof *r);
    auv_backoff_init(&r->backoff, first_us, max_us);
}

bool serial_reopen_report(serial_reopen *r, const char *why)
{
    if (strcmp(why, r->last_error) == 0)
        return false;
    snprintf(r->last_error, sizeof r->last_error, "%s", why);
    return true;
}

void serial_reopen_failed(serial_reopen *r, int64_t now_us) { auv_backoff_failed(&r->backoff, now_us); }

bool serial_reopen_due(const serial_reopen *r, int64_t now_us) { return auv_backoff_due(&r->backoff, now_us); }

bool serial_reopen_opened(serial_reopen *r)
{
    bool again = r->backoff.failures > 0;
    auv_backoff_reset(&r->backoff);
    r->last_error[0] = 0;
    return again;
}

/* ------------------------------------------------------------ the reader's device */

void serial_reader_close_device(serial_reader *r)
{
    if (r->fd >= 0) {
        auv_proc_unwatch_fd(r->p, r->fd);
        close(r->fd);
    }
    r->fd = -1;
}

void serial_reader_device_error(serial_reader *r, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (serial_reopen_report(&r->reopen, msg))
        auv_error(r->device, "%s", msg);
    else
        auv_debug("%s: %s (again)", r->device, msg);
}

void serial_reader_lost(serial_reader *r, const char *why)
{
    serial_reader_device_error(r, "%s", why);
    serial_reader_close_device(r);
    auv_framer_reset(&r->framer);
    r->have_held = false;
    serial_reopen_failed(&r->reopen, auv_clock_now());
    auv_proc_set_state(r->p, AUV_HEARTBEAT_T_STATE_DEGRADED, "reconnecting");
}

void serial_reader_try_open(serial_reader *r)
{
    char why[256];
    serial_device dev;
    int rc = serial_open_device(r->device, &r->line, &dev, why, sizeof why);
    if (rc != SERIAL_OPEN_OK) {
        serial_reader_device_error(r, "%s", why);
        serial_reopen_failed(&r->reopen, auv_clock_now());
        if (rc != SERIAL_OPEN_LINE)
            ++*r->c_open_failures;
        if (rc == SERIAL_OPEN_MISSING)
            auv_proc_set_state(r->p, AUV_HEARTBEAT_T_STATE_DEGRADED, "no device");
        return;
    }
    r->fd = dev.fd;
    r->is_tty = dev.is_tty;
    r->is_file = dev.is_file;
    if (serial_reopen_opened(&r->reopen))
        ++*r->c_reopens;
    auv_info("%s: opened (%s%s)", r->device,
             r->is_tty ? "terminal" : r->is_file ? "recording, replay " : "stream",
             r->is_file ? (r->fast ? "as fast as possible" : "at the recorded pace") : "");
    auv_proc_set_state(r->p, AUV_HEARTBEAT_T_STATE_OK, "ok");
    if (r->is_file) {
        serial_reader_start_replay(r);
    } else if (serial_reader_watch(r) != 0) {
        serial_reader_lost(r, "too many descriptors watched");
        return;
    }
    if (r->spec.on_open)
        r->spec.on_open(r->spec.user, r);
}

void serial_reader_on_retry_tick(auv_proc *p, void *user)
{
    serial_reader *r = user;
    if (auv_proc_replaying(p))
        return;
    if (r->fd < 0 && !r->finished && serial_reopen_due(&r->reopen, auv_clock_now()))
        serial_reader_try_open(r);
}
