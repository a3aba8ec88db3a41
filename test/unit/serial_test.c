/* lib/serial, part by part: the line against a real pseudo-terminal (openpty),
 * reopening and its backoff, the replay's pacing and a whole replay of a PD0
 * recording through the reader, recording into a temporary file; and the reader
 * losing a pseudo-terminal and opening the next one behind the same path. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include "pd0/pd0.h"
#include "serial/serial.h"

static char tmpdir[64];

static int make_tmpdir(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/serial_test.XXXXXX");
    if (!mkdtemp(tmpdir)) return -1;
    setenv("AUV_RUN_DIR", tmpdir, 1); /* the reader's process logs there */
    return 0;
}

static int remove_tmpdir(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static void tmp_path(char *buf, size_t len, const char *name) { snprintf(buf, len, "%s/%s", tmpdir, name); }

/* ------------------------------------------------------------------ the line */

static void test_framing_text(void **state)
{
    (void)state;
    serial_line l = {0};
    assert_int_equal(serial_parse_framing("7E1", &l), 0);
    assert_int_equal(l.data_bits, 7);
    assert_int_equal(l.parity, 'E');
    assert_int_equal(l.stop_bits, 1);
    assert_int_equal(serial_parse_framing("8O2", &l), 0);
    assert_int_equal(l.parity, 'O');
    assert_int_equal(l.stop_bits, 2);
    const char *bad[] = {"9N1", "8X1", "8N3", "8N", "8N11", "", NULL};
    for (int i = 0; i < 7; i++) assert_int_equal(serial_parse_framing(bad[i], &l), -1);
    assert_true(serial_baud_supported(9600));
    assert_true(serial_baud_supported(115200));
    assert_false(serial_baud_supported(9601));
}

static void test_configure_sets_a_pty(void **state)
{
    (void)state;
    int master, slave;
    assert_int_equal(openpty(&master, &slave, NULL, NULL, NULL), 0);
    serial_line l = {.baud = 19200};
    assert_int_equal(serial_parse_framing("7E2", &l), 0);
    assert_int_equal(serial_configure(slave, &l), 0);
    struct termios tio;
    assert_int_equal(tcgetattr(slave, &tio), 0);
    assert_int_equal(cfgetispeed(&tio), B19200);
    assert_int_equal(cfgetospeed(&tio), B19200);
    /* Linux's pty keeps 8 data bits without parity whatever is asked (a real port
     * takes them); the speed, the stop bits and raw mode it keeps. */
    assert_true(tio.c_cflag & CSTOPB);
    assert_true(tio.c_cflag & CREAD);
    assert_false(tio.c_lflag & (ICANON | ECHO)); /* raw: bytes as they come */
    assert_int_equal(tio.c_cc[VMIN], 0);
    l.baud = 12345;
    errno = 0;
    assert_int_equal(serial_configure(slave, &l), -1);
    assert_int_equal(errno, EINVAL);
    close(slave);
    close(master);
}

static void test_open_device_kinds(void **state)
{
    (void)state;
    serial_line l = {.baud = 9600};
    serial_parse_framing("8N1", &l);
    serial_device dev;
    char why[256] = "", path[128];

    int master, slave;
    char name[128];
    assert_int_equal(openpty(&master, &slave, name, NULL, NULL), 0);
    assert_int_equal(serial_open_device(name, &l, &dev, why, sizeof why), SERIAL_OPEN_OK);
    assert_true(dev.is_tty);
    assert_false(dev.is_file);
    assert_true(fcntl(dev.fd, F_GETFL) & O_NONBLOCK);
    assert_int_equal(write(master, "$SDDBT", 6), 6);
    char buf[16];
    ssize_t n = -1;
    for (int i = 0; i < 200 && n <= 0; i++) {
        n = read(dev.fd, buf, sizeof buf);
        if (n <= 0) usleep(1000);
    }
    assert_int_equal(n, 6);
    assert_memory_equal(buf, "$SDDBT", 6);
    close(dev.fd);
    close(slave);
    close(master);

    tmp_path(path, sizeof path, "recording.bin");
    FILE *f = fopen(path, "wb");
    fputs("bytes", f);
    fclose(f);
    assert_int_equal(serial_open_device(path, &l, &dev, why, sizeof why), SERIAL_OPEN_OK);
    assert_true(dev.is_file);
    assert_false(dev.is_tty);
    assert_false(fcntl(dev.fd, F_GETFL) & O_NONBLOCK); /* read at the replay's pace */
    close(dev.fd);

    assert_int_equal(serial_open_device(tmpdir, &l, &dev, why, sizeof why), SERIAL_OPEN_MISSING);
    assert_int_equal(dev.fd, -1);
    assert_string_equal(why, "cannot open: Is a directory");
    tmp_path(path, sizeof path, "no-such-tty");
    assert_int_equal(serial_open_device(path, &l, &dev, why, sizeof why), SERIAL_OPEN_MISSING);
    assert_string_equal(why, "cannot open: No such file or directory");
}

/* ------------------------------------------------------------------ reopening */

static void test_reopen_backoff_and_reasons(void **state)
{
    (void)state;
    serial_reopen r;
    serial_reopen_init(&r, 500000, 2000000);
    assert_true(serial_reopen_due(&r, 0));
    assert_false(serial_reopen_opened(&r)); /* a first open is not a reopening */
    /* A device that stays missing: its reason once, the attempts further apart. */
    assert_true(serial_reopen_report(&r, "cannot open: No such file or directory"));
    serial_reopen_failed(&r, 1000000);
    assert_false(serial_reopen_due(&r, 1400000));
    assert_true(serial_reopen_due(&r, 1500000));
    assert_false(serial_reopen_report(&r, "cannot open: No such file or directory"));
    serial_reopen_failed(&r, 1500000);
    assert_false(serial_reopen_due(&r, 2400000));
    assert_true(serial_reopen_due(&r, 2500000)); /* doubled: 1 s */
    serial_reopen_failed(&r, 2500000);
    serial_reopen_failed(&r, 4500000);
    assert_false(serial_reopen_due(&r, 6400000));
    assert_true(serial_reopen_due(&r, 6500000)); /* at most 2 s */
    /* Another reason is reported. */
    assert_true(serial_reopen_report(&r, "cannot set the line: Input/output error"));
    /* Open again: counted as a reopening, the backoff and the reason start afresh. */
    assert_true(serial_reopen_opened(&r));
    assert_false(serial_reopen_opened(&r));
    assert_true(serial_reopen_report(&r, "cannot set the line: Input/output error"));
    serial_reopen_failed(&r, 10000000);
    assert_true(serial_reopen_due(&r, 10500000));
}

/* ------------------------------------------------------------------ replay */

static void test_replay_pacing(void **state)
{
    (void)state;
    assert_int_equal(serial_replay_gap_us(1000000, 1500000, 8.0), 500000);  /* the recorded gap */
    assert_int_equal(serial_replay_gap_us(1000000, 1000000, 8.0), 1000);    /* two at once */
    assert_int_equal(serial_replay_gap_us(-1, 1500000, 8.0), 125000);      /* unknown: the nominal rate */
    assert_int_equal(serial_replay_gap_us(1000000, -1, 8.0), 125000);
    assert_int_equal(serial_replay_gap_us(2000000, 1000000, 4.0), 250000); /* back in time */
    assert_int_equal(serial_replay_gap_us(0, SERIAL_MAX_PACE_GAP_US, 8.0), SERIAL_MAX_PACE_GAP_US);
    assert_int_equal(serial_replay_gap_us(0, SERIAL_MAX_PACE_GAP_US + 1, 8.0), 125000); /* a pause in the recording */
}

/* What a process sees of the reader's records. */
typedef struct {
    int records, rejected, timed;
    uint32_t ensembles[16];
    const uint8_t *timed_rec; /* what record_time saw last, not yet delivered */
    size_t timed_len;
    int64_t times[16];
    bool timed_before_each;
} sink;

static void on_record(void *user, int status, const uint8_t *rec, size_t len)
{
    sink *s = user;
    if (status != AUV_FRAMING_OK) {
        s->rejected++;
        return;
    }
    /* record_time saw these very bytes, at this address, just before. */
    if (s->timed_rec != rec || s->timed_len != len) s->timed_before_each = false;
    s->timed_rec = NULL;
    pd0_ensemble e;
    assert_int_equal(pd0_decode(rec, len, &e), PD0_DECODE_OK);
    if (s->records < 16) s->ensembles[s->records] = e.ensemble;
    s->records++;
}

static int64_t record_time(void *user, const uint8_t *rec, size_t len)
{
    sink *s = user;
    if (s->timed_rec) s->timed_before_each = false; /* two without a delivery between */
    s->timed_rec = rec;
    s->timed_len = len;
    pd0_ensemble e;
    if (pd0_decode(rec, len, &e) != PD0_DECODE_OK || !e.has_rtc) return -1;
    if (s->timed < 16) s->times[s->timed] = e.rtc_utime;
    s->timed++;
    return e.rtc_utime;
}

static auv_proc *start_proc(const char *device, const char *replay, const char *output)
{
    char set_device[256], set_replay[64], set_output[256];
    snprintf(set_device, sizeof set_device, "t.device=\"%s\"", device);
    snprintf(set_replay, sizeof set_replay, "t.replay=\"%s\"", replay);
    snprintf(set_output, sizeof set_output, "t.output=\"%s\"", output ? output : "");
    char name[] = "serial_test", lcm[] = "--lcm-url", memq[] = "memq://", set[] = "--set";
    char *argv[] = {name, lcm, memq, set, set_device, set, set_replay, set, set_output, NULL};
    auv_proc_spec spec = {.name = "t", .summary = "serial_test"};
    int status;
    return auv_proc_start(9, argv, &spec, &status);
}

/* Five ensembles 0.5 s apart by their clock, then a corrupt one, then two more. */
static size_t write_recording(const char *path, uint8_t *all, size_t cap)
{
    size_t at = 0;
    for (int i = 0; i < 7; i++) {
        pd0_encode_input in = {.ensemble = (uint32_t)(100 + i), .coord = PD0_COORD_SHIP, .beam_angle_deg = 20,
                               .sound_speed = 1500, .year = 2026, .month = 1, .day = 2, .hour = 3,
                               .minute = 4, .second = 5 + i / 2, .hundredths = (i % 2) * 50,
                               .has_bottom_track = true, .bt_valid = {true, true, true, true}};
        size_t n = pd0_encode(&in, all + at, cap - at);
        assert_true(n > 0);
        if (i == 5) all[at + 20] ^= 0xff; /* a bad checksum */
        at += n;
    }
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(all, 1, at, f), at);
    fclose(f);
    return at;
}

static void replay_recording(const char *mode)
{
    char path[128], out[128];
    tmp_path(path, sizeof path, "ensembles.pd0");
    tmp_path(out, sizeof out, "recorded.pd0");
    unlink(out);
    uint8_t all[4096];
    size_t bytes = write_recording(path, all, sizeof all);
    auv_proc *p = start_proc(path, mode, out);
    assert_non_null(p);
    sink s = {.timed_before_each = true};
    serial_reader_spec spec = {.section = "t", .find = pd0_frame_find, .on_record = on_record,
                               .record_time = record_time, .user = &s, .default_baud = 9600,
                               .default_rate_hz = 8.0};
    serial_reader *r = serial_reader_start(p, &spec);
    assert_non_null(r);
    assert_true(serial_reader_is_recording(r));
    assert_false(serial_reader_is_terminal(r));
    for (int i = 0; i < 20000 && !serial_reader_finished(r); i++) auv_proc_step(p, 1000);
    assert_true(serial_reader_finished(r));
    /* Every good ensemble once, in order; the corrupt one rejected on the way. */
    assert_int_equal(s.records, 6);
    assert_int_equal(s.rejected, 1);
    static const uint32_t want[6] = {100, 101, 102, 103, 104, 106};
    for (int i = 0; i < 6; i++) assert_int_equal(s.ensembles[i], want[i]);
    assert_true(s.timed_before_each);
    assert_int_equal(s.timed, 6);
    assert_int_equal(s.times[1] - s.times[0], 500000); /* the times pacing goes by */
    assert_int_equal(serial_reader_framer(r)->bad_checksums, 1);
    serial_reader_free(r);
    auv_proc_free(p);
    /* And every byte read was recorded as it came. */
    FILE *f = fopen(out, "rb");
    assert_non_null(f);
    uint8_t back[4096];
    assert_int_equal(fread(back, 1, sizeof back, f), bytes);
    fclose(f);
    assert_memory_equal(back, all, bytes);
}

static void test_replay_fast(void **state)
{
    (void)state;
    replay_recording("fast");
}

static void test_replay_paced(void **state)
{
    (void)state;
    /* At warp 100 the 3 s of the recording take 30 ms of wall time. */
    setenv("AUV_WARP", "100", 1);
    replay_recording("paced");
    unsetenv("AUV_WARP");
}

/* ------------------------------------------------------------------ recording */

static void test_recorder(void **state)
{
    (void)state;
    char path[128];
    tmp_path(path, sizeof path, "raw.bin");
    unlink(path);
    serial_recorder rec;
    assert_int_equal(serial_recorder_open(&rec, path), 0);
    assert_int_equal(serial_recorder_write(&rec, (const uint8_t *)"abc", 3), 0);
    assert_int_equal(serial_recorder_write(&rec, (const uint8_t *)"", 0), 0);
    assert_int_equal(serial_recorder_write(&rec, (const uint8_t *)"def", 3), 0);
    serial_recorder_close(&rec);
    /* Opened again: appended, not overwritten. */
    assert_int_equal(serial_recorder_open(&rec, path), 0);
    assert_int_equal(serial_recorder_write(&rec, (const uint8_t *)"g", 1), 0);
    serial_recorder_close(&rec);
    char buf[16] = "";
    FILE *f = fopen(path, "rb");
    assert_int_equal(fread(buf, 1, sizeof buf, f), 7);
    fclose(f);
    assert_string_equal(buf, "abcdefg");
    /* A full disk stops the recording, once; the reader goes on. */
    assert_int_equal(serial_recorder_open(&rec, "/dev/full"), 0);
    errno = 0;
    assert_int_equal(serial_recorder_write(&rec, (const uint8_t *)"x", 1), -1);
    assert_int_equal(errno, ENOSPC);
    assert_int_equal(rec.fd, -1);
    assert_int_equal(serial_recorder_write(&rec, (const uint8_t *)"x", 1), 0);
    tmp_path(path, sizeof path, "no-such-dir/raw.bin");
    assert_int_equal(serial_recorder_open(&rec, path), -1);
    assert_int_equal(rec.fd, -1);
}

/* ------------------------------------------------------------------ the reader reopening a pty */

static void line_of(void *user, int status, const uint8_t *rec, size_t len)
{
    (void)rec, (void)len;
    if (status == AUV_FRAMING_OK) (*(int *)user)++;
}

static void pump(auv_proc *p, int ms)
{
    for (int i = 0; i < ms; i++) auv_proc_step(p, 1000);
}

static void test_reader_reopens_a_lost_pty(void **state)
{
    (void)state;
    char link[128], name[128];
    tmp_path(link, sizeof link, "dvl-link");
    int master, slave;
    assert_int_equal(openpty(&master, &slave, name, NULL, NULL), 0);
    close(slave);
    unlink(link);
    assert_int_equal(symlink(name, link), 0);
    auv_proc *p = start_proc(link, "paced", NULL);
    assert_non_null(p);
    int records = 0;
    serial_reader_spec spec = {.section = "t", .find = pd0_frame_find, .on_record = line_of, .user = &records,
                               .default_baud = 9600, .default_rate_hz = 8.0};
    serial_reader *r = serial_reader_start(p, &spec);
    assert_non_null(r);
    assert_true(serial_reader_is_terminal(r));
    uint8_t ens[PD0_ENCODED_BYTES];
    pd0_encode_input in = {.ensemble = 1, .coord = PD0_COORD_SHIP, .beam_angle_deg = 20, .has_bottom_track = true};
    size_t n = pd0_encode(&in, ens, sizeof ens);
    assert_int_equal(write(master, ens, n), (ssize_t)n);
    for (int i = 0; i < 2000 && records < 1; i++) auv_proc_step(p, 1000);
    assert_int_equal(records, 1);
    /* The instrument goes away: its pty closes, the path leads nowhere for a while. */
    close(master);
    for (int i = 0; i < 2000 && serial_reader_is_open(r); i++) auv_proc_step(p, 1000);
    assert_false(serial_reader_is_open(r));
    pump(p, 50);
    assert_false(serial_reader_is_open(r));
    /* It comes back on another pty behind the same path: opened again, and read. */
    assert_int_equal(openpty(&master, &slave, name, NULL, NULL), 0);
    unlink(link);
    assert_int_equal(symlink(name, link), 0);
    for (int i = 0; i < 30000 && !serial_reader_is_open(r); i++) auv_proc_step(p, 1000);
    assert_true(serial_reader_is_terminal(r));
    assert_int_equal(write(master, ens, n), (ssize_t)n);
    for (int i = 0; i < 2000 && records < 2; i++) auv_proc_step(p, 1000);
    assert_int_equal(records, 2);
    assert_int_equal(*auv_proc_counter(p, "reopens"), 1);
    assert_int_equal(*auv_proc_counter(p, "records"), 2);
    serial_reader_free(r);
    auv_proc_free(p);
    close(slave);
    close(master);
    unlink(link);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_framing_text),
        cmocka_unit_test(test_configure_sets_a_pty),
        cmocka_unit_test(test_open_device_kinds),
        cmocka_unit_test(test_reopen_backoff_and_reasons),
        cmocka_unit_test(test_replay_pacing),
        cmocka_unit_test(test_replay_fast),
        cmocka_unit_test(test_replay_paced),
        cmocka_unit_test(test_recorder),
        cmocka_unit_test(test_reader_reopens_a_lost_pty),
    };
    return cmocka_run_group_tests(tests, make_tmpdir, remove_tmpdir);
}
