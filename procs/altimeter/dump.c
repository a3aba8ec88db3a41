/* auv-altimeter --dump FILE: {"altitude_m": X} per reading, before any windowing. */
#include "dump.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "altimeter/altimeter.h"
#include "framing/framing.h"

typedef struct {
    const char *path;
    FILE *out, *err;
    unsigned long readings, ignored, invalid;
} dump_ctx;

/* The shortest text that reads back as the same double (JSON has no leading zeros). */
static void print_number(FILE *out, double v)
{
    char buf[40];
    for (int prec = 1; prec <= 17; prec++) {
        snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (strtod(buf, NULL) == v)
            break;
    }
    fputs(buf, out);
}

static void on_event(void *ctx, int status, const uint8_t *rec, size_t len, uint64_t offset)
{
    dump_ctx *c = ctx;
    if (status == AUV_FRAMING_BAD_CHECKSUM) {
        fprintf(c->err, "auv-altimeter: %s: offset %llu: bad NMEA checksum: %.*s\n", c->path,
                (unsigned long long)offset, (int)len, (const char *)rec);
        return;
    }
    if (status != AUV_FRAMING_OK) {
        fprintf(c->err, "auv-altimeter: %s: offset %llu: line too long\n", c->path,
                (unsigned long long)offset);
        return;
    }
    altimeter_reading r;
    int d = altimeter_decode(rec, len, &r);
    if (d == ALTIMETER_READING) {
        fputs("{\"altitude_m\": ", c->out);
        print_number(c->out, r.metres);
        fputs("}\n", c->out);
        c->readings++;
    } else if (d == ALTIMETER_IGNORED || d == ALTIMETER_NO_ECHO) {
        c->ignored++;
    } else if (len > 0 && rec[0] != '#') { /* capture files carry '#' comment lines */
        c->invalid++;
        fprintf(c->err, "auv-altimeter: %s: offset %llu: not an altimeter record: %.*s\n", c->path,
                (unsigned long long)offset, (int)(len < 60 ? len : 60), (const char *)rec);
    }
}

int altimeter_dump(const char *path, FILE *out, FILE *err)
{
    FILE *in = fopen(path, "rb");
    if (!in) {
        fprintf(err, "auv-altimeter: %s: %s\n", path, strerror(errno));
        return 1;
    }
    static auv_framer framer;
    auv_framer_init(&framer, altimeter_frame_find);
    dump_ctx c = {path, out, err, 0, 0, 0};
    int status = 0;
    if (auv_framer_read_file(&framer, in, on_event, &c) != 0) {
        fprintf(err, "auv-altimeter: %s: %s\n", path, strerror(errno));
        status = 1;
    }
    /* A last line without its line feed is still a line. */
    if (framer.len > 0) {
        const uint8_t nl = '\n';
        auv_framer_write(&framer, &nl, 1);
        const uint8_t *rec;
        size_t len;
        int r;
        while ((r = auv_framer_next(&framer, &rec, &len)) != AUV_FRAMING_NEED_MORE)
            on_event(&c, r, rec, len, 0);
    }
    fprintf(err, "auv-altimeter: %s: %lu readings, %lu other sentences or no echo, %lu invalid, %llu bad checksums\n",
            path, c.readings, c.ignored, c.invalid, (unsigned long long)framer.bad_checksums);
    fclose(in);
    return status;
}
