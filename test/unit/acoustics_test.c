/* Hydrophone packets and the direction solver, with synthetic arrays and known directions. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <string.h>

#include <cmocka.h>

#include "acoustics/acoustics.h"
#include "framer_feed.h"
#include "framing/framing.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static const double C = 1482.0;

/* A tetrahedron-like array (not planar) and a planar square, vehicle frame. */
static acoustics_array volume_array(void)
{
    acoustics_array a = {.n = 4, .speed_of_sound = C, .max_residual_s = 2e-6,
                         .max_norm_error = 0.2, .pinger_below = true};
    double pos[4][3] = {{0.15, 0, 0}, {-0.1, 0.12, 0}, {-0.1, -0.12, 0}, {0, 0, -0.15}};
    memcpy(a.position, pos, sizeof pos);
    return a;
}

static acoustics_array planar_array(void)
{
    acoustics_array a = volume_array();
    double pos[4][3] = {{0.1, 0.1, 0}, {-0.1, 0.1, 0}, {-0.1, -0.1, 0}, {0.1, -0.1, 0}};
    memcpy(a.position, pos, sizeof pos);
    return a;
}

/* Every pair's time difference for a plane wave from direction (bearing, elevation), plus noise. */
static acoustics_packet synth(const acoustics_array *arr, double bearing, double elevation,
                              double noise_s)
{
    acoustics_packet p = {.sequence = 7, .frequency_hz = 30000};
    double u[3] = {cos(elevation) * cos(bearing), cos(elevation) * sin(bearing), sin(elevation)};
    unsigned seed = 12345;
    for (int i = 0; i < arr->n; i++)
        for (int j = i + 1; j < arr->n; j++) {
            double dot = 0;
            for (int k = 0; k < 3; k++)
                dot += (arr->position[j][k] - arr->position[i][k]) * u[k];
            seed = seed * 1103515245u + 12345u;
            double r = ((seed >> 8) & 0xFFFF) / 65535.0 * 2.0 - 1.0;
            p.a[p.n_pairs] = (uint8_t)i;
            p.b[p.n_pairs] = (uint8_t)j;
            p.tdoa_s[p.n_pairs] = -dot / arr->speed_of_sound + noise_s * r;
            p.n_pairs++;
        }
    return p;
}

static double angle_diff(double a, double b)
{
    return fabs(atan2(sin(a - b), cos(a - b)));
}

static void test_volume_array_known_directions(void **state)
{
    (void)state;
    acoustics_array arr = volume_array();
    for (double b = -3.0; b <= 3.0; b += 0.5)
        for (double e = -1.2; e <= 1.2; e += 0.4) {
            acoustics_packet p = synth(&arr, b, e, 0.0);
            acoustics_solution s;
            assert_int_equal(acoustics_solve(&arr, &p, &s), 0);
            assert_true(s.valid);
            assert_true(angle_diff(s.bearing, b) < 1e-6);
            assert_true(fabs(s.elevation - e) < 1e-6);
            assert_true(s.residual_s < 1e-9);
        }
}

static void test_planar_array_below(void **state)
{
    (void)state;
    acoustics_array arr = planar_array();
    for (double b = -3.0; b <= 3.0; b += 0.75)
        for (double e = -1.3; e <= -0.1; e += 0.3) {
            acoustics_packet p = synth(&arr, b, e, 0.0);
            acoustics_solution s;
            assert_int_equal(acoustics_solve(&arr, &p, &s), 0);
            assert_true(angle_diff(s.bearing, b) < 1e-6);
            assert_true(fabs(s.elevation - e) < 1e-6);
        }
}

static void test_noise_small_error(void **state)
{
    (void)state;
    acoustics_array arr = volume_array();
    /* 20 ns of timing noise on 0.15 m baselines: well under a degree. */
    acoustics_packet p = synth(&arr, 1.0, -0.4, 20e-9);
    acoustics_solution s;
    assert_int_equal(acoustics_solve(&arr, &p, &s), 0);
    assert_true(angle_diff(s.bearing, 1.0) < 0.02);
    assert_true(fabs(s.elevation + 0.4) < 0.02);
    assert_true(s.residual_s > 0 && s.residual_s < 2e-6);
}

static void test_inconsistent_rejected(void **state)
{
    (void)state;
    acoustics_array arr = volume_array();
    acoustics_solution s;
    /* One pair's difference swapped in sign: no plane wave fits. */
    acoustics_packet p = synth(&arr, 0.3, -0.5, 0.0);
    p.tdoa_s[0] = -p.tdoa_s[0] + 40e-6;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    assert_false(s.valid);
    assert_true(strlen(s.reason) > 0);
    /* A difference longer than the baseline allows. */
    p = synth(&arr, 0.3, -0.5, 0.0);
    p.tdoa_s[2] = 1e-3;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    /* Every difference scaled up: the fit's length is far from 1. */
    p = synth(&arr, 0.3, -0.5, 0.0);
    for (int i = 0; i < p.n_pairs; i++)
        p.tdoa_s[i] *= 0.3;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    /* A hydrophone the array does not have. */
    p = synth(&arr, 0.3, -0.5, 0.0);
    p.b[0] = 6;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    /* Too few pairs, or pairs along one line. */
    p = synth(&arr, 0.3, -0.5, 0.0);
    p.n_pairs = 1;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    acoustics_array line = arr;
    line.n = 3;
    double pos[3][3] = {{0, 0, 0}, {0.1, 0, 0}, {0.2, 0, 0}};
    memcpy(line.position, pos, sizeof pos);
    p = synth(&line, 0.3, -0.5, 0.0);
    assert_int_equal(acoustics_solve(&line, &p, &s), -1);
}

/* Found by fuzz_acoustics: two pairs gave the SVD two singular values, read as
 * three (an assertion in Eigen: auv-acoustics aborted on such a packet). */
static void test_two_pairs_planar(void **state)
{
    (void)state;
    acoustics_array arr = planar_array();
    arr.n = 3;
    acoustics_packet p = synth(&arr, 0.8, -0.6, 0.0);
    p.n_pairs = 2; /* 0-1 and 0-2: two baselines, one plane */
    acoustics_solution s;
    assert_int_equal(acoustics_solve(&arr, &p, &s), 0);
    assert_true(angle_diff(s.bearing, 0.8) < 1e-6);
    assert_true(fabs(s.elevation + 0.6) < 1e-6);
}

/* A configuration with an infinite or NaN position, or a packet with a NaN
 * time, is refused with a reason (Eigen's SVD is undefined on them). */
static void test_not_finite_rejected(void **state)
{
    (void)state;
    acoustics_array arr = volume_array();
    acoustics_packet p = synth(&arr, 0.3, -0.5, 0.0);
    acoustics_solution s;
    arr.position[1][2] = INFINITY;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    assert_non_null(strstr(s.reason, "not finite"));
    arr = volume_array();
    p.tdoa_s[3] = NAN;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    arr.speed_of_sound = NAN;
    assert_int_equal(acoustics_solve(&arr, &p, &s), -1);
    assert_non_null(strstr(s.reason, "speed of sound"));
}

static void test_world_frame(void **state)
{
    (void)state;
    double v[3] = {1, 0, 0}, w[3], wb;
    acoustics_to_world(v, M_PI / 2, w, &wb);
    assert_true(fabs(w[0]) < 1e-12 && fabs(w[1] - 1) < 1e-12);
    assert_true(fabs(wb - M_PI / 2) < 1e-12);
    double v2[3] = {0, 1, -0.5};
    acoustics_to_world(v2, M_PI, w, &wb);
    assert_true(fabs(w[0]) < 1e-12 && fabs(w[1] + 1) < 1e-12 && w[2] == -0.5);
    assert_true(fabs(wb + M_PI / 2) < 1e-12);
}

static void test_encode_decode_roundtrip(void **state)
{
    (void)state;
    acoustics_array arr = volume_array();
    acoustics_packet p = synth(&arr, 2.0, -0.3, 0.0);
    uint8_t buf[ACOUSTICS_MAX_PACKET];
    size_t n = acoustics_encode(&p, buf, sizeof buf);
    assert_int_equal(n, 4 + 5 + 6 * 6 + 2);
    auv_framing_result f = acoustics_frame_find(buf, n);
    assert_int_equal(f.status, AUV_FRAMING_OK);
    assert_int_equal(f.length, n);
    acoustics_packet q;
    assert_int_equal(acoustics_decode(buf, n, &q), ACOUSTICS_DECODE_OK);
    assert_int_equal(q.sequence, 7);
    assert_true(q.frequency_hz == 30000.0);
    assert_int_equal(q.n_pairs, 6);
    for (int i = 0; i < 6; i++) {
        assert_int_equal(q.a[i], p.a[i]);
        assert_int_equal(q.b[i], p.b[i]);
        assert_true(fabs(q.tdoa_s[i] - p.tdoa_s[i]) <= 0.5e-9);
    }
    /* The CRC: the standard check value of CRC-16/CCITT-FALSE over "123456789". */
    assert_int_equal(acoustics_crc16((const uint8_t *)"123456789", 9), 0x29B1);
    /* Bad pair indices decode as an error, not as a packet. */
    p.b[1] = p.a[1];
    n = acoustics_encode(&p, buf, sizeof buf);
    assert_int_equal(acoustics_decode(buf, n, &q), ACOUSTICS_DECODE_BAD_PAIR);
    p.n_pairs = 0;
    assert_int_equal(acoustics_encode(&p, buf, sizeof buf), 0);
}

typedef struct {
    int seqs[8], got;
} sequences;

/* The sequence numbers of the packets that decode, the first 8. */
static void collect_sequence(void *ctx, const uint8_t *rec, size_t rec_len)
{
    sequences *s = ctx;
    acoustics_packet q;
    if (acoustics_decode(rec, rec_len, &q) == ACOUSTICS_DECODE_OK && s->got < 8)
        s->seqs[s->got++] = q.sequence;
}

static void test_stream_garbage_and_bad_crc(void **state)
{
    (void)state;
    acoustics_array arr = volume_array();
    static uint8_t stream[4096];
    size_t len = 0;
    unsigned seed = 3;
    for (int k = 0; k < 5; k++) {
        for (int g = 0; g < 23 + 11 * k; g++) {
            seed = seed * 1103515245u + 12345u;
            stream[len++] = g % 5 == 0 ? 0xA5 : (uint8_t)(seed >> 16); /* false syncs */
        }
        acoustics_packet p = synth(&arr, 0.5 * k, -0.2, 0.0);
        p.sequence = (uint16_t)(100 + k);
        size_t n = acoustics_encode(&p, stream + len, sizeof stream - len);
        if (k == 2)
            stream[len + 12] ^= 0x01; /* corrupt one packet */
        len += n;
    }
    size_t chunks[] = {1, 5, 64, 4096};
    for (size_t c = 0; c < 4; c++) {
        static auv_framer fr;
        sequences s = {{0}, 0};
        (void)framer_feed(&fr, acoustics_frame_find, stream, len, chunks[c], collect_sequence, &s);
        assert_int_equal(s.got, 4);
        assert_int_equal(s.seqs[0], 100);
        assert_int_equal(s.seqs[1], 101);
        assert_int_equal(s.seqs[2], 103);
        assert_int_equal(s.seqs[3], 104);
        assert_int_equal(fr.bad_checksums, 1);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_volume_array_known_directions),
        cmocka_unit_test(test_planar_array_below),
        cmocka_unit_test(test_noise_small_error),
        cmocka_unit_test(test_inconsistent_rejected),
        cmocka_unit_test(test_two_pairs_planar),
        cmocka_unit_test(test_not_finite_rejected),
        cmocka_unit_test(test_world_frame),
        cmocka_unit_test(test_encode_decode_roundtrip),
        cmocka_unit_test(test_stream_garbage_and_bad_crc),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
