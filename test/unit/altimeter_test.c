/* Altimeter framing, decoding and the spike window, on hand-made lines. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "altimeter/altimeter.h"
#include "framer_feed.h"
#include "framing/framing.h"

/* Collected results of a stream. */
typedef struct {
    double metres[32];
    int formats[32];
    int readings, no_echo, ignored, invalid;
} results;

static void collect(void *ctx, const uint8_t *rec, size_t rec_len)
{
    results *res = ctx;
    altimeter_reading a;
    int d = altimeter_decode(rec, rec_len, &a);
    if (d == ALTIMETER_READING && res->readings < 32) {
        res->metres[res->readings] = a.metres;
        res->formats[res->readings] = a.format;
        res->readings++;
    } else if (d == ALTIMETER_NO_ECHO) {
        res->no_echo++;
    } else if (d == ALTIMETER_IGNORED) {
        res->ignored++;
    } else if (d == ALTIMETER_INVALID) {
        res->invalid++;
    }
}

static void feed(const char *data, size_t len, size_t chunk, results *res, auv_framer *fr)
{
    memset(res, 0, sizeof *res);
    /* Every write takes the whole chunk. */
    assert_int_equal(framer_feed(fr, altimeter_frame_find, (const uint8_t *)data, len, chunk, collect, res), 0);
}

static int decode_str(const char *s, altimeter_reading *a)
{
    return altimeter_decode((const uint8_t *)s, strlen(s), a);
}

static void test_pa500(void **state)
{
    (void)state;
    altimeter_reading a;
    assert_int_equal(decode_str("001.234m", &a), ALTIMETER_READING);
    assert_int_equal(a.format, ALTIMETER_PA500);
    assert_true(a.metres == 1.234);
    assert_int_equal(decode_str("049.990m", &a), ALTIMETER_READING);
    assert_true(a.metres == 49.99);
    assert_int_equal(decode_str("000.000m", &a), ALTIMETER_NO_ECHO);
    assert_int_equal(decode_str("001.234", &a), ALTIMETER_INVALID);
    assert_int_equal(decode_str("0x1.234m", &a), ALTIMETER_INVALID);
    assert_int_equal(decode_str("1.2.3m", &a), ALTIMETER_INVALID);
    assert_int_equal(decode_str("-01.234m", &a), ALTIMETER_INVALID);
    assert_int_equal(decode_str("m", &a), ALTIMETER_INVALID);
    assert_int_equal(decode_str("", &a), ALTIMETER_INVALID);
}

static void test_nmea(void **state)
{
    (void)state;
    altimeter_reading a;
    assert_int_equal(decode_str("$SDDBT,7.7,f,2.3,M,1.3,F*05", &a), ALTIMETER_READING);
    assert_int_equal(a.format, ALTIMETER_NMEA_DBT);
    assert_string_equal(a.talker, "SD");
    assert_true(a.metres == 2.3);
    assert_int_equal(decode_str("$SDDPT,12.5,0.3*62", &a), ALTIMETER_READING);
    assert_int_equal(a.format, ALTIMETER_NMEA_DPT);
    assert_true(a.metres == 12.5);
    assert_int_equal(decode_str("$SDDBT,,f,,M,,F*28", &a), ALTIMETER_NO_ECHO);
    assert_int_equal(decode_str("$ECGLL,5119.881,N,00125.169,E,164326,A,D*52", &a), ALTIMETER_IGNORED);
    assert_int_equal(decode_str("$SDDBT,7.7,f,2.3,X,1.3,F", &a), ALTIMETER_INVALID);
    assert_int_equal(decode_str("$SDDBT,7.7,f,abc,M,1.3,F", &a), ALTIMETER_INVALID);
    assert_int_equal(decode_str("$SD", &a), ALTIMETER_INVALID);
}

static void test_checksum(void **state)
{
    (void)state;
    const char *good = "$SDDBT,7.7,f,2.3,M,1.3,F*05\r\n";
    auv_framing_result f = altimeter_frame_find((const uint8_t *)good, strlen(good));
    assert_int_equal(f.status, AUV_FRAMING_OK);
    assert_int_equal(f.start, 0);
    assert_int_equal(f.length, strlen(good) - 2);
    assert_int_equal(f.consumed, strlen(good));
    const char *bad = "$SDDBT,7.7,f,2.4,M,1.3,F*05\r\n";
    f = altimeter_frame_find((const uint8_t *)bad, strlen(bad));
    assert_int_equal(f.status, AUV_FRAMING_BAD_CHECKSUM);
    assert_int_equal(f.consumed, strlen(bad));
    const char *lower = "$SDDBT,7.9,f,2.4,M,1.3,F*0c\n";
    assert_int_equal(altimeter_frame_find((const uint8_t *)lower, strlen(lower)).status, AUV_FRAMING_OK);
    const char *cut = "$SDDBT,7.9,f,2.4,M,1.3,F*0\n";
    assert_int_equal(altimeter_frame_find((const uint8_t *)cut, strlen(cut)).status,
                     AUV_FRAMING_BAD_CHECKSUM);
}

static const char stream_text[] =
    "\x01\x02\xff\xfe"                              /* binary noise before */
    "001.500m\r\n"
    "$SDDBT,7.7,f,2.3,M,1.3,F*05\r\n"
    "\x80\x81\x00"                                  /* noise between */
    "$SDDBT,7.9,f,2.4,M,1.3,F*0D\r\n"               /* bad checksum (0C) */
    "$ECGLL,5119.881,N,00125.169,E,164326,A,D*52\r\n"
    "zz$SDDPT,12.5,0.3*62\r\n"                      /* printable noise before '$' */
    "000.000m\r\n"
    "002.250m\r\n"
    "\xff\xff\xff\x7f";                             /* noise after, no line feed */

static void test_stream_any_chunking(void **state)
{
    (void)state;
    size_t len = sizeof stream_text - 1;
    size_t chunks[] = {1, 3, 10, 1000};
    for (size_t c = 0; c < sizeof chunks / sizeof chunks[0]; c++) {
        static auv_framer fr;
        results r;
        feed(stream_text, len, chunks[c], &r, &fr);
        assert_int_equal(r.readings, 4);
        assert_true(r.metres[0] == 1.5);
        assert_int_equal(r.formats[0], ALTIMETER_PA500);
        assert_true(r.metres[1] == 2.3);
        assert_int_equal(r.formats[1], ALTIMETER_NMEA_DBT);
        assert_true(r.metres[2] == 12.5);
        assert_int_equal(r.formats[2], ALTIMETER_NMEA_DPT);
        assert_true(r.metres[3] == 2.25);
        assert_int_equal(r.no_echo, 1);
        assert_int_equal(r.ignored, 1);
        assert_int_equal(r.invalid, 0);
        assert_int_equal(fr.bad_checksums, 1);
        assert_true(fr.garbage_bytes >= 9);
    }
}

static void test_overlong_line(void **state)
{
    (void)state;
    char text[600];
    memset(text, 'A', 500);
    strcpy(text + 500, "\r\n003.000m\r\n");
    static auv_framer fr;
    results r;
    feed(text, strlen(text), 7, &r, &fr);
    assert_int_equal(r.readings, 1);
    assert_true(r.metres[0] == 3.0);
    assert_true(fr.bad_records >= 1);
}

static void test_window_rejects_spike(void **state)
{
    (void)state;
    altimeter_window w;
    altimeter_window_init(&w, 3);
    assert_true(altimeter_window_add(&w, 2.0) == 2.0);
    assert_true(altimeter_window_add(&w, 2.2) == 2.1);
    assert_true(altimeter_window_add(&w, 40.0) == 2.2); /* the spike does not come through */
    assert_true(altimeter_window_add(&w, 2.1) == 2.2);
    assert_true(altimeter_window_add(&w, 2.3) == 2.3);
    altimeter_window_init(&w, 1);
    assert_true(altimeter_window_add(&w, 5.0) == 5.0);
    assert_true(altimeter_window_add(&w, 6.0) == 6.0);
    altimeter_window_init(&w, 1000);
    assert_int_equal(w.size, ALTIMETER_MAX_WINDOW);
    altimeter_window_clear(&w);
    assert_true(altimeter_window_add(&w, 1.0) == 1.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pa500),
        cmocka_unit_test(test_nmea),
        cmocka_unit_test(test_checksum),
        cmocka_unit_test(test_stream_any_chunking),
        cmocka_unit_test(test_overlong_line),
        cmocka_unit_test(test_window_rejects_spike),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
