/* PD0 framing and decoding against synthetic ensembles whose every field is known,
 * and the encoder against the decoder (what one writes, the other reads back). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "framer_feed.h"
#include "framing/framing.h"
#include "pd0/pd0.h"

static void put16(uint8_t *p, unsigned v)
{
    p[0] = (uint8_t)(v & 0xFF);
    p[1] = (uint8_t)(v >> 8);
}

/* What a synthetic ensemble holds. */
typedef struct {
    unsigned ensemble;      /* 24 bits: low 16 in bytes 2-3, MSB in byte 11 */
    int coord;              /* 0..3 */
    int n_beams;
    int heading_cdeg, pitch_cdeg, roll_cdeg;
    size_t variable_len;    /* 65 normally */
    int bottom;             /* add a bottom-track block */
    int bt_vel[4];          /* mm/s, -32768 for no data */
    unsigned bt_range_cm[4];/* 24-bit ranges: low 16 bits and an MSB byte */
    int vendor_blocks;      /* extra blocks with unknown IDs, of varying size */
    int profile;            /* a velocity profile block (0x0100) before the bottom track */
} spec;

static spec default_spec(void)
{
    spec s = {.ensemble = 0x012345, .coord = 3, .n_beams = 4, .heading_cdeg = 12345,
              .pitch_cdeg = -250, .roll_cdeg = 175, .variable_len = 65, .bottom = 1,
              .bt_vel = {1234, -567, 89, -10}, .bt_range_cm = {1000, 1020, 0x01F000, 0},
              .vendor_blocks = 0, .profile = 1};
    return s;
}

/* Builds an ensemble per s into out; returns its length with the checksum. */
static size_t build(const spec *s, uint8_t *out)
{
    size_t ntypes = 2 + (s->profile ? 1 : 0) + (s->bottom ? 1 : 0) + (size_t)s->vendor_blocks;
    size_t at = 6 + 2 * ntypes;
    size_t k = 0;
    memset(out, 0, 4096);
    out[0] = 0x7F;
    out[1] = 0x7F;
    out[5] = (uint8_t)ntypes;
    /* fixed leader, 59 bytes */
    put16(out + 6 + 2 * k++, (unsigned)at);
    uint8_t *fl = out + at;
    put16(fl, 0x0000);
    fl[4] = 0x4B;            /* 600 kHz, convex, down */
    fl[5] = 0x41;            /* 20 degrees */
    fl[8] = (uint8_t)s->n_beams;
    fl[9] = 3;               /* cells */
    fl[25] = (uint8_t)((s->coord << 3) | 0x07);
    at += 59;
    /* variable leader */
    put16(out + 6 + 2 * k++, (unsigned)at);
    uint8_t *vl = out + at;
    put16(vl, 0x0080);
    put16(vl + 2, s->ensemble & 0xFFFF);
    vl[11] = (uint8_t)(s->ensemble >> 16);
    put16(vl + 18, (unsigned)s->heading_cdeg);
    put16(vl + 20, (unsigned)(uint16_t)s->pitch_cdeg);
    put16(vl + 22, (unsigned)(uint16_t)s->roll_cdeg);
    put16(vl + 26, 1550);
    static const uint8_t rtc[7] = {26, 12, 14, 6, 30, 5, 25}; /* 2026-12-14 06:30:05.25 */
    memcpy(vl + 4, rtc, sizeof rtc);
    at += s->variable_len;
    if (s->profile) {
        put16(out + 6 + 2 * k++, (unsigned)at);
        put16(out + at, 0x0100);
        /* Profile bytes that look like a header and a bottom-track ID must not confuse anything. */
        out[at + 2] = 0x7F;
        out[at + 3] = 0x7F;
        put16(out + at + 4, 0x0600);
        at += 2 + 3 * 4 * 2;
    }
    for (int v = 0; v < s->vendor_blocks; v++) {
        put16(out + 6 + 2 * k++, (unsigned)at);
        put16(out + at, 0x2022u + (unsigned)v);
        at += 10 + 7 * (size_t)v;
    }
    if (s->bottom) {
        put16(out + 6 + 2 * k++, (unsigned)at);
        uint8_t *bt = out + at;
        put16(bt, 0x0600);
        for (int i = 0; i < 4; i++) {
            put16(bt + 16 + 2 * i, s->bt_range_cm[i] & 0xFFFF);
            put16(bt + 24 + 2 * i, (unsigned)(uint16_t)s->bt_vel[i]);
            bt[77 + i] = (uint8_t)(s->bt_range_cm[i] >> 16);
        }
        at += 85;
    }
    at += 2; /* reserved word before the checksum */
    put16(out + 2, (unsigned)at);
    put16(out + at, pd0_checksum(out, at));
    return at + 2;
}

static void test_decode_all_fields(void **state)
{
    (void)state;
    uint8_t buf[4096];
    spec s = default_spec();
    size_t n = build(&s, buf);
    auv_framing_result f = pd0_frame_find(buf, n);
    assert_int_equal(f.status, AUV_FRAMING_OK);
    assert_int_equal(f.start, 0);
    assert_int_equal(f.length, n);
    assert_int_equal(f.consumed, n);
    pd0_ensemble e;
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_int_equal(e.ensemble, 0x012345);
    assert_int_equal(e.coord, PD0_COORD_EARTH);
    assert_int_equal(e.n_beams, 4);
    assert_true(e.convex);
    assert_false(e.looking_up);
    assert_true(e.beam_angle_deg == 20.0);
    assert_true(e.has_attitude);
    assert_true(e.heading_deg > 123.4499 && e.heading_deg < 123.4501);
    assert_true(e.pitch_deg > -2.5001 && e.pitch_deg < -2.4999);
    assert_true(e.roll_deg > 1.7499 && e.roll_deg < 1.7501);
    assert_true(e.has_temperature);
    assert_true(e.has_rtc);
    assert_int_equal(e.rtc_utime, 1797229805250000LL); /* date -u -d '2026-12-14 06:30:05.25' +%s */
    assert_true(e.has_bottom_track);
    assert_true(e.bt_valid[0] && e.bt_valid[3]);
    assert_true(e.bt_velocity_mps[0] > 1.2339 && e.bt_velocity_mps[0] < 1.2341);
    assert_true(e.bt_velocity_mps[1] > -0.5671 && e.bt_velocity_mps[1] < -0.5669);
    assert_true(e.bt_range_m[0] > 9.999 && e.bt_range_m[0] < 10.001);
    /* The range MSB byte carries bits 16-23. */
    assert_true(e.bt_range_m[2] > 0x01F000 * 0.01 - 1e-6 && e.bt_range_m[2] < 0x01F000 * 0.01 + 1e-6);
    assert_true(e.bt_range_m[3] == 0.0);
    assert_int_equal(e.n_skipped, 1);
    assert_true(pd0_bottom_lock(&e));
}

typedef struct {
    unsigned *numbers;
    int max, got;
} numbered;

/* Every record the framer hands out decodes; its number is kept. */
static void collect(void *ctx, const uint8_t *rec, size_t rec_len)
{
    numbered *n = ctx;
    pd0_ensemble e;
    assert_int_equal(pd0_decode(rec, rec_len, &e), PD0_DECODE_OK);
    if (n->got < n->max)
        n->numbers[n->got] = e.ensemble;
    n->got++;
}

/* Runs a byte stream through a framer, in chunks of `chunk` bytes, and collects the ensembles' numbers. */
static int feed(const uint8_t *data, size_t len, size_t chunk, unsigned *numbers, int max,
                auv_framer *fr)
{
    numbered n = {numbers, max, 0};
    /* Every write takes the whole chunk. */
    assert_int_equal(framer_feed(fr, pd0_frame_find, data, len, chunk, collect, &n), 0);
    return n.got;
}

static size_t garbage(uint8_t *p, size_t n, unsigned seed)
{
    for (size_t i = 0; i < n; i++) {
        seed = seed * 1103515245u + 12345u;
        p[i] = (uint8_t)(seed >> 16);
        if (i % 17 == 3)
            p[i] = 0x7F; /* plenty of false header bytes */
    }
    return n;
}

/* Garbage before, between and after ensembles; varying sizes; delivered in chunks and one byte at a time. */
static void test_stream_with_garbage(void **state)
{
    (void)state;
    static uint8_t stream[64 * 1024];
    size_t len = 0;
    len += garbage(stream + len, 333, 1);
    for (unsigned i = 0; i < 6; i++) {
        spec s = default_spec();
        s.ensemble = 100 + i;
        s.vendor_blocks = (int)(i % 3); /* ensemble sizes vary */
        s.profile = (int)(i % 2);
        len += build(&s, stream + len);
        len += garbage(stream + len, 50 + 31 * i, 7 + i);
    }
    len += garbage(stream + len, 200, 99);
    size_t chunks[] = {1, 2, 7, 64, 4096};
    for (size_t c = 0; c < sizeof chunks / sizeof chunks[0]; c++) {
        static auv_framer fr;
        unsigned numbers[16];
        int got = feed(stream, len, chunks[c], numbers, 16, &fr);
        assert_int_equal(got, 6);
        for (unsigned i = 0; i < 6; i++)
            assert_int_equal(numbers[i], 100 + i);
        assert_int_equal(fr.records, 6);
        assert_true(fr.garbage_bytes >= 333);
    }
}

static void test_bad_checksum_rejected_next_found(void **state)
{
    (void)state;
    static uint8_t stream[8192];
    spec s = default_spec();
    s.ensemble = 1;
    size_t a = build(&s, stream);
    stream[a / 2] ^= 0x40; /* corrupt the first */
    s.ensemble = 2;
    size_t b = build(&s, stream + a);
    static auv_framer fr;
    unsigned numbers[4];
    int got = feed(stream, a + b, 1, numbers, 4, &fr);
    assert_int_equal(got, 1);
    assert_int_equal(numbers[0], 2);
    assert_int_equal(fr.bad_checksums, 1);
}

/* An ensemble cut short and followed by a whole one: the whole one survives. */
static void test_truncated_then_whole(void **state)
{
    (void)state;
    static uint8_t stream[8192];
    spec s = default_spec();
    s.ensemble = 1;
    size_t a = build(&s, stream);
    a = a * 2 / 3;
    s.ensemble = 2;
    size_t b = build(&s, stream + a);
    static auv_framer fr;
    unsigned numbers[4];
    int got = feed(stream, a + b, 5, numbers, 4, &fr);
    assert_int_equal(got, 1);
    assert_int_equal(numbers[0], 2);
}

static void test_need_more_keeps_partial(void **state)
{
    (void)state;
    uint8_t buf[4096];
    spec s = default_spec();
    size_t n = build(&s, buf);
    for (size_t cut = 0; cut < n; cut++) {
        auv_framing_result f = pd0_frame_find(buf, cut);
        assert_int_equal(f.status, AUV_FRAMING_NEED_MORE);
        assert_int_equal(f.consumed, 0); /* the start is kept: nothing dropped */
    }
    /* A trailing lone 7F is kept: it may begin a header. */
    uint8_t g[3] = {0x01, 0x02, 0x7F};
    auv_framing_result f = pd0_frame_find(g, 3);
    assert_int_equal(f.status, AUV_FRAMING_NEED_MORE);
    assert_int_equal(f.consumed, 2);
}

static void test_false_sync_rejected_quickly(void **state)
{
    (void)state;
    /* 7F 7F with a huge byte count and offsets that make no sense: rejected
     * without waiting for 60 kB. */
    uint8_t g[16] = {0x7F, 0x7F, 0x00, 0xF0, 0x00, 0x02, 0x55, 0x00, 0x99, 0x00, 0, 0, 0, 0, 0, 0};
    auv_framing_result f = pd0_frame_find(g, sizeof g);
    assert_int_equal(f.status, AUV_FRAMING_BAD_RECORD);
    assert_int_equal(f.consumed, 1);
}

static void test_short_variable_leader(void **state)
{
    (void)state;
    uint8_t buf[4096];
    spec s = default_spec();
    s.variable_len = 24; /* through roll, no temperature */
    size_t n = build(&s, buf);
    pd0_ensemble e;
    assert_int_equal(pd0_frame_find(buf, n).status, AUV_FRAMING_OK);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_true(e.has_attitude);
    assert_false(e.has_temperature);
    assert_true(e.roll_deg > 1.7499 && e.roll_deg < 1.7501);
    assert_true(e.has_bottom_track); /* the block after it is still found by its offset */
    assert_true(e.bt_valid[0]);

    s.variable_len = 10; /* stops before the MSB and the attitude */
    n = build(&s, buf);
    assert_int_equal(pd0_frame_find(buf, n).status, AUV_FRAMING_OK);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_true(e.has_variable_leader);
    assert_false(e.has_attitude);
    assert_int_equal(e.ensemble, 0x2345);
    assert_true(e.has_bottom_track);
}

static void test_coordinate_frames(void **state)
{
    (void)state;
    uint8_t buf[4096];
    for (int c = 0; c < 4; c++) {
        spec s = default_spec();
        s.coord = c;
        size_t n = build(&s, buf);
        pd0_ensemble e;
        assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
        assert_int_equal(e.coord, c);
    }
    assert_string_equal(pd0_coord_name(PD0_COORD_BEAM), "beam");
    assert_string_equal(pd0_coord_name(PD0_COORD_INSTRUMENT), "instrument");
    assert_string_equal(pd0_coord_name(PD0_COORD_SHIP), "ship");
    assert_string_equal(pd0_coord_name(PD0_COORD_EARTH), "earth");
}

static void test_no_data_and_three_beam(void **state)
{
    (void)state;
    uint8_t buf[4096];
    pd0_ensemble e;
    /* Earth frame, 3-beam solution: no error velocity, still a lock. */
    spec s = default_spec();
    s.bt_vel[3] = -32768;
    size_t n = build(&s, buf);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_false(e.bt_valid[3]);
    assert_true(e.bt_velocity_mps[3] == 0.0);
    assert_true(pd0_bottom_lock(&e));
    /* Earth frame with a missing horizontal component: no lock. */
    s.bt_vel[1] = -32768;
    n = build(&s, buf);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_false(pd0_bottom_lock(&e));
    /* Beam frame: three beams suffice, two do not. */
    s = default_spec();
    s.coord = PD0_COORD_BEAM;
    s.bt_vel[2] = -32768;
    n = build(&s, buf);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_true(pd0_bottom_lock(&e));
    s.bt_vel[0] = -32768;
    n = build(&s, buf);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_false(pd0_bottom_lock(&e));
    /* A 3-beam instrument in beam coordinates: the fourth slot is never valid. */
    s = default_spec();
    s.coord = PD0_COORD_BEAM;
    s.n_beams = 3;
    n = build(&s, buf);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_int_equal(e.n_beams, 3);
    assert_false(e.bt_valid[3]);
    assert_true(pd0_bottom_lock(&e));
}

static void test_missing_bottom_track(void **state)
{
    (void)state;
    uint8_t buf[4096];
    spec s = default_spec();
    s.bottom = 0;
    s.vendor_blocks = 2;
    size_t n = build(&s, buf);
    pd0_ensemble e;
    assert_int_equal(pd0_frame_find(buf, n).status, AUV_FRAMING_OK);
    assert_int_equal(pd0_decode(buf, n, &e), PD0_DECODE_OK);
    assert_false(e.has_bottom_track);
    assert_false(pd0_bottom_lock(&e));
    assert_int_equal(e.n_skipped, 3); /* the profile and both vendor blocks */
}

static void test_decode_rejects_bad_structure(void **state)
{
    (void)state;
    uint8_t buf[4096];
    spec s = default_spec();
    size_t n = build(&s, buf);
    pd0_ensemble e;
    assert_int_equal(pd0_decode(buf, 5, &e), PD0_DECODE_TOO_SHORT);
    uint8_t copy[4096];
    memcpy(copy, buf, n);
    put16(copy + 8, 0xFFF0); /* the variable leader's offset, beyond the end */
    assert_int_equal(pd0_decode(copy, n, &e), PD0_DECODE_BAD_OFFSET);
    memcpy(copy, buf, n);
    put16(copy + 6 + 2 * 4, 0x0055); /* the fixed leader's ID (4 data types: it starts at 14) */
    assert_int_equal(pd0_decode(copy, n, &e), PD0_DECODE_NO_FIXED);
    /* No data types at all (found by fuzzing: the first offset was read unset). */
    memcpy(copy, buf, n);
    copy[5] = 0;
    assert_int_equal(pd0_decode(copy, n, &e), PD0_DECODE_NO_FIXED);
}

/* The values the simulator's DVL gives the encoder, as a Workhorse would hold them. */
static pd0_encode_input encode_input(void)
{
    pd0_encode_input in = {
        .ensemble = 0x02abcd, .coord = PD0_COORD_SHIP, .looking_up = false, .beam_angle_deg = 20,
        .heading_deg = 123.45, .pitch_deg = -2.5, .roll_deg = 1.75, .temperature_c = 18.25,
        .salinity_ppt = 0, .sound_speed = 1482, .transducer_depth = 1.5,
        .year = 2026, .month = 12, .day = 17, .hour = 3, .minute = 4, .second = 5, .hundredths = 67,
        .has_bottom_track = true, .bt_velocity = {0.512, -0.034, 0.002, -0.001},
        .bt_valid = {true, true, true, true}, .bt_range = {3.08, 3.1, 3.12, 3.04},
    };
    return in;
}

static void encode_decode(const pd0_encode_input *in, pd0_ensemble *out)
{
    uint8_t buf[PD0_ENCODED_BYTES];
    size_t n = pd0_encode(in, buf, sizeof buf);
    assert_true(n > 0 && n <= sizeof buf);
    auv_framing_result f = pd0_frame_find(buf, n);
    assert_int_equal(f.status, AUV_FRAMING_OK);
    assert_int_equal(f.start, 0);
    assert_int_equal(f.length, n);
    assert_int_equal(pd0_decode(buf, n, out), PD0_DECODE_OK);
}

static void test_encode_decode_round_trip(void **state)
{
    (void)state;
    pd0_encode_input in = encode_input();
    pd0_ensemble e;
    encode_decode(&in, &e);
    assert_int_equal(e.n_beams, 4);
    assert_int_equal(e.coord, PD0_COORD_SHIP);
    assert_false(e.looking_up);
    assert_true(e.convex);
    assert_true(e.three_beam_allowed);
    assert_true(fabs(e.beam_angle_deg - 20.0) < 1e-9);
    assert_true(e.has_variable_leader);
    assert_int_equal(e.ensemble, 0x02abcd);
    assert_true(e.has_attitude);
    assert_true(fabs(e.heading_deg - 123.45) < 0.006);
    assert_true(fabs(e.pitch_deg + 2.5) < 0.006);
    assert_true(fabs(e.roll_deg - 1.75) < 0.006);
    assert_true(e.has_temperature);
    assert_true(fabs(e.temperature_c - 18.25) < 0.006);
    assert_true(e.has_rtc);
    /* 2026-12-17 03:04:05.67 UTC */
    assert_int_equal(e.rtc_utime, INT64_C(1797476645670000));
    assert_true(e.has_bottom_track);
    assert_int_equal(e.n_data_types, 3);
    assert_int_equal(e.n_skipped, 0);
    for (int i = 0; i < 4; i++) {
        assert_true(e.bt_valid[i]);
        assert_true(fabs(e.bt_velocity_mps[i] - in.bt_velocity[i]) < 0.0006);
        assert_true(fabs(e.bt_range_m[i] - in.bt_range[i]) < 0.006);
    }
    assert_true(pd0_bottom_lock(&e));
}

static void test_encode_frames_no_data_and_clamps(void **state)
{
    (void)state;
    for (int coord = PD0_COORD_BEAM; coord <= PD0_COORD_EARTH; coord++) {
        pd0_encode_input in = encode_input();
        in.coord = coord;
        in.looking_up = coord == PD0_COORD_EARTH;
        pd0_ensemble e;
        encode_decode(&in, &e);
        assert_int_equal(e.coord, coord);
        assert_int_equal(e.looking_up, coord == PD0_COORD_EARTH);
    }
    /* A beam without bottom, a NaN velocity, a heading past 360, a range beyond 24 bits. */
    pd0_encode_input in = encode_input();
    in.bt_valid[1] = false;
    in.bt_velocity[2] = NAN;
    in.heading_deg = 370.5;
    in.bt_range[3] = 1e9;
    pd0_ensemble e;
    encode_decode(&in, &e);
    assert_false(e.bt_valid[1]);
    assert_false(e.bt_valid[2]);
    assert_true(e.bt_valid[0] && e.bt_valid[3]);
    assert_true(fabs(e.heading_deg - 10.5) < 0.006);
    assert_true(fabs(e.bt_range_m[3] - 0xffffff * 0.01) < 1e-6);
    /* Without bottom track: two data types, and the decoder says so. */
    in = encode_input();
    in.has_bottom_track = false;
    encode_decode(&in, &e);
    assert_int_equal(e.n_data_types, 2);
    assert_false(e.has_bottom_track);
    assert_false(pd0_bottom_lock(&e));
    /* Too small a buffer for the whole ensemble: nothing written. */
    uint8_t small[PD0_ENCODED_BYTES - 1];
    in.has_bottom_track = true;
    assert_int_equal(pd0_encode(&in, small, sizeof small), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_decode_all_fields),
        cmocka_unit_test(test_stream_with_garbage),
        cmocka_unit_test(test_bad_checksum_rejected_next_found),
        cmocka_unit_test(test_truncated_then_whole),
        cmocka_unit_test(test_need_more_keeps_partial),
        cmocka_unit_test(test_false_sync_rejected_quickly),
        cmocka_unit_test(test_short_variable_leader),
        cmocka_unit_test(test_coordinate_frames),
        cmocka_unit_test(test_no_data_and_three_beam),
        cmocka_unit_test(test_missing_bottom_track),
        cmocka_unit_test(test_decode_rejects_bad_structure),
        cmocka_unit_test(test_encode_decode_round_trip),
        cmocka_unit_test(test_encode_frames_no_data_and_clamps),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
