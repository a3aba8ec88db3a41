/* auv-acoustics: hydrophone packets in, the pinger's direction out (PING). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "acoustics/acoustics.h"
#include <auv_ping_t.h>
#include <auv_vehicle_state_t.h>
#include "clock/clock.h"
#include "log/log.h"
#include "proc/proc.h"
#include "serial/serial.h"

typedef struct {
    auv_proc *p;
    serial_reader *reader;
    acoustics_array array;
    auv_vehicle_state_t state;
    int64_t state_received; /* when it came, this clock */
    bool have_state;
    int64_t state_timeout_us;
    int64_t *c_pings, *c_rejected;
} acoustics_proc;

static void on_record(void *user, int status, const uint8_t *rec, size_t len)
{
    acoustics_proc *a = user;
    if (status != AUV_FRAMING_OK)
        return; /* counted and logged by the reader */
    acoustics_packet pkt;
    int rc = acoustics_decode(rec, len, &pkt);
    if (rc != ACOUSTICS_DECODE_OK) {
        char what[64];
        snprintf(what, sizeof what, "an undecodable packet (%d)", rc);
        serial_reader_reject(a->reader, what);
        return;
    }
    acoustics_solution sol;
    bool valid = acoustics_solve(&a->array, &pkt, &sol) == 0;
    int16_t pa[ACOUSTICS_MAX_PAIRS], pb[ACOUSTICS_MAX_PAIRS];
    auv_ping_t m;
    memset(&m, 0, sizeof m);
    m.utime = auv_clock_now();
    m.sequence = pkt.sequence;
    m.n_pairs = pkt.n_pairs;
    for (int i = 0; i < pkt.n_pairs; i++) {
        pa[i] = pkt.a[i];
        pb[i] = pkt.b[i];
    }
    m.pair_a = pa;
    m.pair_b = pb;
    m.tdoa = pkt.tdoa_s;
    m.frequency = pkt.frequency_hz;
    m.valid = valid;
    if (valid) {
        m.bearing = sol.bearing;
        m.elevation = sol.elevation;
        m.residual = sol.residual_s;
        memcpy(m.direction_vehicle, sol.direction_vehicle, sizeof m.direction_vehicle);
        m.world_valid = a->have_state && a->state.heading_valid &&
                        auv_clock_fresh(m.utime, a->state.utime, a->state_received, a->state_timeout_us);
        if (m.world_valid)
            acoustics_to_world(sol.direction_vehicle, a->state.heading, m.direction_world,
                               &m.world_bearing);
        ++*a->c_pings;
    } else {
        ++*a->c_rejected;
        auv_warn(serial_reader_device(a->reader), "ping %u rejected: %s", (unsigned)pkt.sequence, sol.reason);
    }
    auv_ping_t_publish(auv_proc_lcm(a->p), "PING", &m);
}

static void on_state(const lcm_recv_buf_t *rbuf, const char *channel, const auv_vehicle_state_t *msg,
                     void *user)
{
    (void)rbuf;
    (void)channel;
    acoustics_proc *a = user;
    if (!isfinite(msg->heading))
        return;
    a->state = *msg;
    a->state_received = auv_clock_now();
    a->have_state = true;
}

static int load_array(auv_proc *p, acoustics_array *arr)
{
    size_t n = 0;
    int rc = auv_config_vec3s(auv_proc_config(p), "acoustics.hydrophones", arr->position,
                              ACOUSTICS_MAX_HYDROPHONES, &n);
    if (rc != AUV_CONFIG_OK || n < 2 || n > ACOUSTICS_MAX_HYDROPHONES) {
        auv_error("acoustics.hydrophones", "needs 2 to %d positions [x, y, z] in the vehicle frame (%s)",
                  ACOUSTICS_MAX_HYDROPHONES,
                  rc != AUV_CONFIG_OK ? auv_config_error(auv_proc_config(p)) : "wrong count");
        return -1;
    }
    arr->n = (int)n;
    arr->speed_of_sound = auv_proc_real(p, "acoustics.speed_of_sound", 1500.0);
    arr->max_residual_s = auv_proc_real(p, "acoustics.max_residual", 5e-6);
    arr->max_norm_error = auv_proc_real(p, "acoustics.max_norm_error", 0.25);
    arr->pinger_below = auv_proc_bool(p, "acoustics.pinger_below", true);
    return 0;
}

int main(int argc, char **argv)
{
    auv_proc_spec spec = {.name = "acoustics",
                          .summary = "reads the hydrophone board; solves the pinger's direction; publishes PING",
                          .needs_config = true};
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p)
        return status;
    static acoustics_proc a;
    a.p = p;
    if (load_array(p, &a.array) != 0) {
        auv_proc_free(p);
        return 78;
    }
    a.state_timeout_us = (int64_t)(auv_proc_real(p, "acoustics.state_timeout", 1.0) * 1e6);
    a.c_pings = auv_proc_counter(p, "pings");
    a.c_rejected = auv_proc_counter(p, "rejected");
    auv_vehicle_state_t_subscription_t *sub_state =
        auv_vehicle_state_t_subscribe(auv_proc_lcm(p), "STATE", on_state, &a);
    serial_reader_spec rs = {.section = "acoustics", .find = acoustics_frame_find, .on_record = on_record,
                             .user = &a, .default_baud = 115200, .default_rate_hz = 0.5};
    a.reader = serial_reader_start(p, &rs);
    if (a.reader)
        status = auv_proc_run(p);
    else
        status = 78;
    serial_reader_free(a.reader);
    auv_vehicle_state_t_unsubscribe(auv_proc_lcm(p), sub_state);
    auv_proc_free(p);
    return status;
}
