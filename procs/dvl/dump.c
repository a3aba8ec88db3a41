/* auv-dvl --dump FILE: one JSON object a line per ensemble with a valid checksum. */
#include "dump.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

#include "framing/framing.h"
#include "pd0/pd0.h"

typedef struct {
    const char *path;
    FILE *out, *err;
} dump_ctx;

static void print_ensemble(FILE *out, const pd0_ensemble *e)
{
    fprintf(out, "{\"ensemble\": %u, \"coord\": ", (unsigned)e->ensemble);
    if (e->coord == PD0_COORD_UNKNOWN)
        fputs("null", out);
    else
        fprintf(out, "\"%s\"", pd0_coord_name(e->coord));
    if (e->has_attitude)
        fprintf(out, ", \"heading_deg\": %.2f, \"pitch_deg\": %.2f, \"roll_deg\": %.2f",
                e->heading_deg, e->pitch_deg, e->roll_deg);
    else
        fputs(", \"heading_deg\": null, \"pitch_deg\": null, \"roll_deg\": null", out);
    if (e->has_bottom_track) {
        fputs(", \"bt_velocity_mps\": [", out);
        for (int i = 0; i < 4; i++) {
            if (i)
                fputs(", ", out);
            if (e->bt_valid[i])
                fprintf(out, "%.3f", e->bt_velocity_mps[i]);
            else
                fputs("null", out);
        }
        fputs("], \"bt_range_m\": [", out);
        for (int i = 0; i < 4; i++) {
            if (i)
                fputs(", ", out);
            if (e->bt_range_m[i] > 0.0)
                fprintf(out, "%.2f", e->bt_range_m[i]);
            else
                fputs("null", out);
        }
        fputc(']', out);
    }
    fputs("}\n", out);
}

static void on_event(void *ctx, int status, const uint8_t *rec, size_t len, uint64_t offset)
{
    dump_ctx *c = ctx;
    if (status == AUV_FRAMING_BAD_CHECKSUM) {
        fprintf(c->err, "auv-dvl: %s: offset %llu: bad checksum, ensemble skipped\n", c->path,
                (unsigned long long)offset);
        return;
    }
    if (status != AUV_FRAMING_OK)
        return; /* a false sync: garbage */
    pd0_ensemble e;
    int d = pd0_decode(rec, len, &e);
    if (d == PD0_DECODE_OK)
        print_ensemble(c->out, &e);
    else
        fprintf(c->err, "auv-dvl: %s: offset %llu: undecodable ensemble (%d)\n", c->path,
                (unsigned long long)offset, d);
}

int dvl_dump(const char *path, FILE *out, FILE *err)
{
    FILE *in = fopen(path, "rb");
    if (!in) {
        fprintf(err, "auv-dvl: %s: %s\n", path, strerror(errno));
        return 1;
    }
    static auv_framer framer;
    auv_framer_init(&framer, pd0_frame_find);
    dump_ctx c = {path, out, err};
    int status = 0;
    if (auv_framer_read_file(&framer, in, on_event, &c) != 0) {
        fprintf(err, "auv-dvl: %s: %s\n", path, strerror(errno));
        status = 1;
    }
    if (framer.len > 0)
        fprintf(err, "auv-dvl: %s: %zu bytes at the end form no complete ensemble\n", path,
                framer.len);
    fprintf(err, "auv-dvl: %s: %llu ensembles, %llu bad checksums, %llu bytes of garbage\n", path,
            (unsigned long long)framer.records, (unsigned long long)framer.bad_checksums,
            (unsigned long long)framer.garbage_bytes);
    fclose(in);
    return status;
}
