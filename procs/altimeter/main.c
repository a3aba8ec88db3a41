/* auv-altimeter: PA500 and NMEA depth lines in, the altitude above the floor out (ALTIMETER). */
#include <stdio.h>
#include <string.h>

#include "altimeter/altimeter.h"
#include <auv_altitude_t.h>
#include "clock/clock.h"
#include "dump.h"
#include "log/log.h"
#include "proc/proc.h"
#include "serial/serial.h"

typedef struct {
    auv_proc *p;
    serial_reader *reader;
    altimeter_window window;
    double min_range, max_range;
    int64_t *c_readings, *c_no_echo, *c_out_of_range, *c_ignored;
} altimeter_proc;

static void publish(altimeter_proc *a, int8_t status, int8_t format, double altitude, double raw)
{
    auv_altitude_t m;
    memset(&m, 0, sizeof m);
    m.utime = auv_clock_now();
    m.status = status;
    m.format = format;
    m.altitude = altitude;
    m.raw = raw;
    auv_altitude_t_publish(auv_proc_lcm(a->p), "ALTIMETER", &m);
}

static void on_record(void *user, int status, const uint8_t *rec, size_t len)
{
    altimeter_proc *a = user;
    if (status != AUV_FRAMING_OK)
        return; /* counted and logged by the reader */
    altimeter_reading r;
    int d = altimeter_decode(rec, len, &r);
    switch (d) {
    case ALTIMETER_READING:
        if (r.metres < a->min_range || r.metres > a->max_range) {
            ++*a->c_out_of_range;
            publish(a, AUV_ALTITUDE_T_STATUS_OUT_OF_RANGE, (int8_t)r.format, 0.0, r.metres);
            return;
        }
        ++*a->c_readings;
        publish(a, AUV_ALTITUDE_T_STATUS_OK, (int8_t)r.format,
                altimeter_window_add(&a->window, r.metres), r.metres);
        return;
    case ALTIMETER_NO_ECHO:
        ++*a->c_no_echo;
        publish(a, AUV_ALTITUDE_T_STATUS_NO_ECHO, (int8_t)r.format, 0.0, 0.0);
        return;
    case ALTIMETER_IGNORED:
        ++*a->c_ignored;
        return;
    default: {
        char what[96];
        snprintf(what, sizeof what, "not an altimeter line: \"%.*s\"", (int)(len < 40 ? len : 40),
                 (const char *)rec);
        serial_reader_reject(a->reader, what);
    }
    }
}

int main(int argc, char **argv)
{
    /* --dump needs no configuration, no LCM and no clock: handled before anything else. */
    if (argc >= 2 && strcmp(argv[1], "--dump") == 0) {
        if (argc != 3) {
            fprintf(stderr, "usage: auv-altimeter --dump FILE\n");
            return 2;
        }
        return altimeter_dump(argv[2], stdout, stderr);
    }
    auv_proc_spec spec = {
        .name = "altimeter",
        .summary = "reads a PA500 or NMEA (DBT/DPT) altimeter; publishes ALTIMETER",
        .options_help = "  --dump FILE   print every reading of FILE as JSON lines and exit\n",
        .needs_config = true,
    };
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p)
        return status;
    static altimeter_proc a;
    a.p = p;
    altimeter_window_init(&a.window, (int)auv_proc_real(p, "altimeter.window", 1));
    a.min_range = auv_proc_real(p, "altimeter.min_range", 0.1);
    a.max_range = auv_proc_real(p, "altimeter.max_range", 50.0);
    a.c_readings = auv_proc_counter(p, "readings");
    a.c_no_echo = auv_proc_counter(p, "no_echo");
    a.c_out_of_range = auv_proc_counter(p, "out_of_range");
    a.c_ignored = auv_proc_counter(p, "other_sentences");
    serial_reader_spec rs = {.section = "altimeter", .find = altimeter_frame_find, .on_record = on_record,
                             .user = &a, .default_baud = 9600, .default_rate_hz = 10.0};
    a.reader = serial_reader_start(p, &rs);
    if (!a.reader) {
        auv_proc_free(p);
        return 78;
    }
    status = auv_proc_run(p);
    serial_reader_free(a.reader);
    auv_proc_free(p);
    return status;
}
