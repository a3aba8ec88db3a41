/* Replaying a recording (the device is a regular file): records at the recorded
 * pace, by the protocol's own timestamps (else the nominal rate), or as fast as
 * possible; a rejected record is delivered on the way like live input. */
#include "serial/serial_private.h"

#include <string.h>

#include <auv_heartbeat_t.h>
#include "log/log.h"

int64_t serial_replay_gap_us(int64_t prev_time, int64_t next_time, double rate_hz)
{
    if (prev_time >= 0 && next_time >= prev_time && next_time - prev_time <= SERIAL_MAX_PACE_GAP_US)
        return next_time - prev_time > 0 ? next_time - prev_time : 1000;
    return (int64_t)(1e6 / rate_hz);
}

/* The next OK record into `held` (rejections are delivered on the way).
 * False at the end of the file. */
static bool frame_next(serial_reader *r)
{
    for (;;) {
        const uint8_t *rec;
        size_t len;
        uint64_t garbage = r->framer.garbage_bytes;
        int st = auv_framer_next(&r->framer, &rec, &len);
        serial_reader_count_garbage(r, r->framer.garbage_bytes - garbage);
        if (st == AUV_FRAMING_OK) {
            memcpy(r->held, rec, len);
            r->held_len = len;
            r->have_held = true;
            r->held_time = r->spec.record_time ? r->spec.record_time(r->spec.user, r->held, len) : -1;
            return true;
        }
        if (st != AUV_FRAMING_NEED_MORE) {
            serial_reader_count(r, st);
            r->spec.on_record(r->spec.user, st, rec, len);
            continue;
        }
        if (serial_reader_read(r) <= 0)
            return false;
    }
}

static void deliver_held(serial_reader *r)
{
    r->have_held = false;
    serial_reader_count(r, AUV_FRAMING_OK);
    r->spec.on_record(r->spec.user, AUV_FRAMING_OK, r->held, r->held_len);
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
    auv_proc_set_timer_period(p, r->replay_timer, serial_replay_gap_us(t, r->held_time, r->rate_hz));
}

void serial_reader_start_replay(serial_reader *r)
{
    r->replay_timer = auv_proc_add_timer(r->p, r->fast ? FAST_TICK_US : 1000, on_replay_tick, r);
}
