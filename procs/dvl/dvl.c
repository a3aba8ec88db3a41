#include "dvl.h"

#include <math.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>

#include <auv_dvl_t.h>
#include <auv_vehicle_state_t.h>
#include "clock/clock.h"
#include "log/log.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define DEG (M_PI / 180.0)
#define STATE_PERIOD_US 100000 /* STATE at 10 Hz at least, also while the DVL is silent */
/* The instrument's clock is taken up afresh when it steps further than this between
 * two ensembles (it was set), or strays further than this from the arrivals (a
 * backlog longer than that, a clock that stopped). Only the intervals matter to dead
 * reckoning, and nav_update has its own max_gap for those it will integrate across. */
#define INSTRUMENT_CLOCK_MAX_STEP_US 10000000
#define INSTRUMENT_CLOCK_MAX_DRIFT_US 5000000

static double mean_range(const pd0_ensemble *e)
{
    double sum = 0;
    int n = 0;
    for (int i = 0; i < 4; i++)
        if (e->bt_range_m[i] > 0.0) {
            sum += e->bt_range_m[i];
            n++;
        }
    return n ? sum / n : 0.0;
}

static void publish_dvl(dvl_proc *d, const pd0_ensemble *e, int64_t utime)
{
    const auv_framer *f = serial_reader_framer(d->reader);
    auv_dvl_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime;
    m.ensemble = (int32_t)e->ensemble;
    m.coord = (int8_t)(e->coord < 0 ? 0 : e->coord);
    m.heading = e->heading_deg * DEG;
    m.pitch = e->pitch_deg * DEG;
    m.roll = e->roll_deg * DEG;
    m.temperature = e->has_temperature ? e->temperature_c : 0.0;
    for (int i = 0; i < 4; i++) {
        m.bt_valid[i] = e->has_bottom_track && e->bt_valid[i];
        m.bt_velocity[i] = m.bt_valid[i] ? e->bt_velocity_mps[i] : 0.0;
        m.bt_range[i] = e->has_bottom_track ? e->bt_range_m[i] : 0.0;
    }
    m.bottom_lock = d->nav.velocity_valid;
    if (d->nav.velocity_valid)
        memcpy(m.velocity_vehicle, d->nav.velocity_vehicle, sizeof m.velocity_vehicle);
    m.altitude = d->dvl_altitude;
    m.bad_checksums = (int32_t)f->bad_checksums;
    m.resyncs = (int32_t)(f->bad_records + f->bad_checksums);
    m.instrument_utime = e->has_rtc ? e->rtc_utime : 0;
    auv_dvl_t_publish(auv_proc_lcm(d->p), "DVL", &m);
}

static void publish_state(dvl_proc *d, int64_t now)
{
    if (d->sub_prior) {
        if (now < d->resume_deadline) return;
        /* nobody restated a state: this is a fresh start */
        auv_tick_t_unsubscribe(auv_proc_lcm(d->p), d->sub_prior);
        d->sub_prior = NULL;
    }
    nav_age(&d->nav, now + d->nav_offset);
    auv_vehicle_state_t s;
    memset(&s, 0, sizeof s);
    s.utime = now;
    s.position[0] = d->nav.position[0];
    s.position[1] = d->nav.position[1];
    s.position_valid = d->nav.position_valid;
    s.velocity_valid = d->nav.velocity_valid;
    if (s.velocity_valid) {
        s.velocity[0] = d->nav.velocity_world[0];
        s.velocity[1] = d->nav.velocity_world[1];
    }
    s.heading_valid = d->nav.heading_valid && d->have_ensemble &&
                      now - d->last_utime <= d->nav.cfg.max_gap_us;
    s.heading = d->nav.heading;
    s.angular_velocity = s.heading_valid ? d->nav.yaw_rate : 0.0;
    if (d->have_ensemble) {
        s.pitch = d->last.pitch_deg * DEG;
        s.roll = d->last.roll_deg * DEG;
    }
    s.dvl_utime = d->have_ensemble ? d->last_utime : 0;
    /* Z from the depth process, never from the DVL. */
    if (d->have_depth) {
        s.depth = d->depth.depth;
        s.depth_rate = d->depth.depth_rate;
        s.position[2] = -d->depth.depth;
        s.velocity[2] = -d->depth.depth_rate;
        s.depth_utime = d->depth.utime;
        s.depth_valid = d->depth.valid && auv_clock_fresh(now, d->depth.utime, d->depth_received, d->depth_timeout_us);
    }
    /* Altitude: the altimeter when it is fresh, else the DVL's beams when locked. */
    if (d->have_altitude && d->altitude.status == AUV_ALTITUDE_T_STATUS_OK &&
        auv_clock_fresh(now, d->altitude.utime, d->altitude_received, d->altitude_timeout_us)) {
        s.altitude = d->altitude.altitude;
        s.altitude_valid = true;
    } else if (d->nav.velocity_valid && d->dvl_altitude > 0.0) {
        s.altitude = d->dvl_altitude;
        s.altitude_valid = true;
    }
    if (s.altitude_valid)
        s.altitude_rate = nav_rate_update(&d->altitude_rate, s.altitude, now);
    else
        nav_rate_reset(&d->altitude_rate);
    /* Losing the position is a fault of the device (no bottom lock, no ensembles): on ERROR. */
    if (d->position_was_valid && !s.position_valid)
        auv_warn(serial_reader_device(d->reader), "no bottom lock for %.1f s: the position is not known",
                 d->nav.cfg.lock_timeout_s);
    else if (!d->position_was_valid && s.position_valid && d->last_state_utime)
        auv_info("%s: bottom lock: the position is known again", serial_reader_device(d->reader));
    d->position_was_valid = s.position_valid;
    auv_vehicle_state_t_publish(auv_proc_lcm(d->p), "STATE", &s);
    d->last_state_utime = now;
    ++*d->c_state;
}

/* What dead reckoning takes from an ensemble: its compass heading and the DVL's
 * velocity over ground. */
static nav_sample nav_sample_of(const pd0_ensemble *e, int64_t utime)
{
    nav_sample s = {.utime = utime, .heading_valid = e->has_attitude, .heading_deg = e->heading_deg};
    s.velocity_valid = pd0_velocity_over_ground(e, s.velocity);
    return s;
}

/* Each record is decoded once: a replayed one by record_time, which the reader
 * calls just before handing the same bytes to on_record (serial.h). */
static int decode(dvl_proc *d, const uint8_t *rec, size_t len, pd0_ensemble *e)
{
    if (d->decoded_rec == rec && d->decoded_len == len) {
        d->decoded_rec = NULL;
        *e = d->decoded;
        return d->decoded_status;
    }
    return pd0_decode(rec, len, e);
}

static void on_record(void *user, int status, const uint8_t *rec, size_t len)
{
    dvl_proc *d = user;
    if (status != AUV_FRAMING_OK)
        return; /* counted and logged by the reader */
    pd0_ensemble e;
    int rc = decode(d, rec, len, &e);
    if (rc != PD0_DECODE_OK) {
        char what[96];
        snprintf(what, sizeof what, "an ensemble with a valid checksum cannot be decoded (%d)", rc);
        ++*d->c_undecodable;
        serial_reader_reject(d->reader, what);
        return;
    }
    if (!e.has_attitude) {
        /* Without heading the velocity cannot be turned into the world: not published. */
        char what[96];
        snprintf(what, sizeof what, "ensemble %u has no heading (variable leader missing or short)",
                 (unsigned)e.ensemble);
        ++*d->c_incomplete;
        serial_reader_reject(d->reader, what);
        return;
    }
    int64_t now = auv_clock_now();
    int64_t sample_time = now;
    if (serial_reader_is_recording(d->reader) && e.has_rtc)
        sample_time = e.rtc_utime;
    else if (e.has_rtc)
        sample_time = auv_device_clock_map(&d->instrument_clock, e.rtc_utime, now, INSTRUMENT_CLOCK_MAX_STEP_US,
                                           INSTRUMENT_CLOCK_MAX_DRIFT_US);
    /* A clock that goes back or jumps (another recording, an RTC reset) only
     * restarts the integration: nav_update integrates no gap <= 0 or > max_gap. */
    d->nav_offset = sample_time - now;
    nav_sample sample = nav_sample_of(&e, sample_time);
    nav_update(&d->nav, &sample);
    d->dvl_altitude = d->nav.velocity_valid ? mean_range(&e) : 0.0;
    d->last = e;
    d->last_utime = now;
    d->have_ensemble = true;
    ++*d->c_ensembles;
    publish_dvl(d, &e, now);
    publish_state(d, now);
}

static int64_t record_time(void *user, const uint8_t *rec, size_t len)
{
    dvl_proc *d = user;
    d->decoded_status = pd0_decode(rec, len, &d->decoded);
    d->decoded_rec = rec;
    d->decoded_len = len;
    if (d->decoded_status != PD0_DECODE_OK || !d->decoded.has_rtc)
        return -1;
    return d->decoded.rtc_utime;
}

static void on_open(void *user, serial_reader *r)
{
    dvl_proc *d = user;
    if (!serial_reader_is_terminal(r) && d->sub_prior) {
        /* A recording replayed: its own start is the start, nothing to take up. */
        auv_tick_t_unsubscribe(auv_proc_lcm(d->p), d->sub_prior);
        d->sub_prior = NULL;
    }
    if (!serial_reader_is_terminal(r) || !d->start_command[0])
        return;
    /* A Workhorse takes commands ended by CR. */
    char cmd[64];
    int n = snprintf(cmd, sizeof cmd, "%s\r", d->start_command);
    if (serial_reader_send(r, cmd, (size_t)n) == 0)
        auv_info("%s: sent %s (start pinging)", serial_reader_device(r), d->start_command);
}

static void on_depth(const lcm_recv_buf_t *rbuf, const char *channel, const auv_depth_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    dvl_proc *d = user;
    if (!isfinite(msg->depth) || !isfinite(msg->depth_rate))
        return;
    d->depth = *msg;
    d->depth_received = auv_clock_now();
    d->have_depth = true;
}

static void on_altimeter(const lcm_recv_buf_t *rbuf, const char *channel, const auv_altitude_t *msg,
                         void *user)
{
    (void)rbuf;
    (void)channel;
    dvl_proc *d = user;
    if (!isfinite(msg->altitude))
        return;
    d->altitude = *msg;
    d->altitude_received = auv_clock_now();
    d->have_altitude = true;
}

/* The state an earlier dvl process published, as the behavior's TICK carries it,
 * heard before this one has a fix of its own: after a crash and restart, dead
 * reckoning goes on from where it was instead of jumping back to start_pos. Only a
 * valid, fresh position counts, and only once. */
static void on_prior_state(const lcm_recv_buf_t *rbuf, const char *channel, const auv_tick_t *tick, void *user)
{
    (void)rbuf;
    (void)channel;
    dvl_proc *d = user;
    const auv_vehicle_state_t *msg = &tick->state;
    int64_t now = auv_clock_now(), age = auv_clock_since(now, msg->utime), window = (int64_t)d->resume_window_us;
    if (!d->sub_prior || !msg->position_valid || !isfinite(msg->position[0]) ||
        !isfinite(msg->position[1]) || age > window || age < -window)
        return;
    d->nav.position[0] = msg->position[0];
    d->nav.position[1] = msg->position[1];
    auv_info("resuming dead reckoning at [%.3f, %.3f] from the last published state (%.2f s old)", msg->position[0],
             msg->position[1], (double)age * 1e-6);
    auv_tick_t_unsubscribe(auv_proc_lcm(d->p), d->sub_prior);
    d->sub_prior = NULL;
}

static void on_state_tick(auv_proc *p, void *user)
{
    (void)p;
    dvl_proc *d = user;
    int64_t now = auv_clock_now();
    if (now - d->last_state_utime >= STATE_PERIOD_US)
        publish_state(d, now);
}

int dvl_proc_init(dvl_proc *d, auv_proc *p)
{
    memset(d, 0, sizeof *d);
    d->p = p;
    nav_config c;
    memset(&c, 0, sizeof c);
    c.zero_heading = auv_proc_real(p, "dvl.zero_heading", 0.0);
    c.angle_to_forward = auv_proc_real(p, "dvl.angle_to_forward", 0.0);
    static const double zero[3] = {0, 0, 0};
    auv_proc_vec3(p, "dvl.offset_from_center", zero, c.offset_from_center);
    auv_proc_vec3(p, "dvl.start_pos", zero, c.start_pos);
    c.lock_timeout_s = auv_proc_real(p, "dvl.lock_timeout", 2.0);
    c.rate_time_constant_s = auv_proc_real(p, "dvl.rate_time_constant", 0.3);
    c.max_gap_us = (int64_t)(auv_proc_real(p, "dvl.max_gap", 1.0) * 1e6);
    nav_init(&d->nav, &c);
    nav_rate_init(&d->altitude_rate, c.rate_time_constant_s);
    d->depth_timeout_us = (int64_t)(auv_proc_real(p, "dvl.depth_timeout", 1.0) * 1e6);
    d->altitude_timeout_us = (int64_t)(auv_proc_real(p, "dvl.altitude_timeout", 1.0) * 1e6);
    d->start_command = auv_proc_string(p, "dvl.start_command", "CS");
    d->c_ensembles = auv_proc_counter(p, "ensembles");
    d->c_undecodable = auv_proc_counter(p, "undecodable");
    d->c_incomplete = auv_proc_counter(p, "incomplete");
    d->c_state = auv_proc_counter(p, "state_published");
    d->sub_depth = auv_depth_t_subscribe(auv_proc_lcm(p), "DEPTH", on_depth, d);
    d->sub_altitude = auv_altitude_t_subscribe(auv_proc_lcm(p), "ALTIMETER", on_altimeter, d);
    auv_proc_add_timer(p, STATE_PERIOD_US, on_state_tick, d);
    d->resume_window_us = auv_proc_real(p, "dvl.resume_window", 5.0) * 1e6;
    if (d->resume_window_us > 0) {
        d->sub_prior = auv_tick_t_subscribe(auv_proc_lcm(p), "TICK", on_prior_state, d);
        /* Ticks come ten times a second: two of them is long enough to hear one. */
        d->resume_deadline = auv_clock_now() + (int64_t)(auv_proc_real(p, "dvl.resume_wait", 0.25) * 1e6);
    }
    serial_reader_spec spec = {
        .section = "dvl", .find = pd0_frame_find, .on_record = on_record, .on_open = on_open,
        .record_time = record_time, .user = d, .default_baud = 9600, .default_rate_hz = 8.0,
    };
    d->reader = serial_reader_start(p, &spec);
    return d->reader ? 0 : -1;
}

void dvl_proc_fini(dvl_proc *d)
{
    serial_reader_free(d->reader);
    d->reader = NULL;
    auv_depth_t_unsubscribe(auv_proc_lcm(d->p), d->sub_depth);
    auv_altitude_t_unsubscribe(auv_proc_lcm(d->p), d->sub_altitude);
    if (d->sub_prior) auv_tick_t_unsubscribe(auv_proc_lcm(d->p), d->sub_prior);
}
