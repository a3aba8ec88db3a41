#include "framing/framing.h"

#include <string.h>

void auv_framer_init(auv_framer *f, auv_framing_fn find)
{
    memset(f, 0, sizeof *f);
    f->find = find;
}

static void drop(auv_framer *f, size_t n)
{
    if (n >= f->len) {
        f->len = 0;
        return;
    }
    memmove(f->buf, f->buf + n, f->len - n);
    f->len -= n;
}

/* Drops what the last record handed out still occupies, so the space and the
 * tail reflect what is really free. */
static void settle(auv_framer *f)
{
    if (f->pending) {
        drop(f, f->pending);
        f->pending = 0;
    }
}

uint8_t *auv_framer_tail(auv_framer *f)
{
    settle(f);
    return f->buf + f->len;
}

size_t auv_framer_space(auv_framer *f)
{
    settle(f);
    return sizeof f->buf - f->len;
}

void auv_framer_push(auv_framer *f, size_t n)
{
    size_t room = sizeof f->buf - f->len;
    f->len += n < room ? n : room;
}

size_t auv_framer_write(auv_framer *f, const uint8_t *data, size_t len)
{
    size_t room = auv_framer_space(f);
    size_t n = len < room ? len : room;
    memcpy(f->buf + f->len, data, n);
    f->len += n;
    return n;
}

int auv_framer_next(auv_framer *f, const uint8_t **rec, size_t *rec_len)
{
    settle(f);
    auv_framing_result r = f->find(f->buf, f->len);
    f->garbage_bytes += r.garbage;
    *rec = NULL;
    *rec_len = 0;
    if (r.status == AUV_FRAMING_NEED_MORE) {
        drop(f, r.consumed);
        /* A finder that needs more while the buffer is full would stall the
         * stream forever: no protocol here has records that long, so the
         * bytes are garbage. */
        if (f->len == sizeof f->buf) {
            f->garbage_bytes += f->len;
            f->len = 0;
        }
        return AUV_FRAMING_NEED_MORE;
    }
    /* The record stays in place until the next call; moving it now would
     * invalidate the pointer handed out. */
    *rec = f->buf + r.start;
    *rec_len = r.status == AUV_FRAMING_OK || r.status == AUV_FRAMING_BAD_CHECKSUM ? r.length : 1;
    f->pending = r.consumed;
    if (r.status == AUV_FRAMING_OK)
        f->records++;
    else if (r.status == AUV_FRAMING_BAD_CHECKSUM)
        f->bad_checksums++;
    else
        f->bad_records++;
    return r.status;
}

void auv_framer_reset(auv_framer *f)
{
    f->len = 0;
    f->pending = 0;
}

int auv_framer_read_file(auv_framer *f, FILE *in, auv_framing_event_fn on_event, void *ctx)
{
    uint64_t offset = 0; /* file offset of f->buf[0] */
    for (;;) {
        size_t n = fread(auv_framer_tail(f), 1, auv_framer_space(f), in);
        if (n == 0)
            return ferror(in) ? -1 : 0;
        auv_framer_push(f, n);
        for (;;) {
            size_t before = f->len;
            const uint8_t *rec;
            size_t rec_len;
            int r = auv_framer_next(f, &rec, &rec_len);
            offset += before - f->len; /* garbage dropped from the front */
            if (r == AUV_FRAMING_NEED_MORE)
                break;
            on_event(ctx, r, rec, rec_len, offset + (uint64_t)(rec - f->buf));
            offset += f->pending;
        }
    }
}
