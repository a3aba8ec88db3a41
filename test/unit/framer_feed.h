/* The framing tests' one copy of the device-side loop: bytes written into an
 * auv_framer in chunks, as a serial line delivers them, each complete record
 * taken out before the next write. Shared by the unit tests (test/unit) and the
 * fuzzers (test/fuzz, by a relative include). */
#ifndef AUV_TEST_FRAMER_FEED_H
#define AUV_TEST_FRAMER_FEED_H

#include "framing/framing.h"

#include <stddef.h>
#include <stdint.h>

/* A record the framer found (AUV_FRAMING_OK), valid until the call returns. */
typedef void (*framer_feed_record_fn)(void *ctx, const uint8_t *rec, size_t len);

/* Starts fr on find, then writes data[0..len) into it `chunk` bytes at a time; after each
 * write hands every record to on_record until the framer needs more. Rejected records (bad
 * checksums, bad records) are only counted in fr, as the device processes skip them. A
 * write the framer takes short is written again from where it stopped. Returns how many
 * writes were short: 0 whenever each chunk fits beside a partial record, which a unit test
 * asserts. */
static inline size_t framer_feed(auv_framer *fr, auv_framing_fn find, const uint8_t *data, size_t len,
                                 size_t chunk, framer_feed_record_fn on_record, void *ctx)
{
    size_t short_writes = 0;
    auv_framer_init(fr, find);
    for (size_t at = 0; at < len;) {
        size_t n = len - at < chunk ? len - at : chunk;
        size_t took = auv_framer_write(fr, data + at, n);
        short_writes += took != n;
        at += took;
        const uint8_t *rec;
        size_t rec_len;
        int r;
        while ((r = auv_framer_next(fr, &rec, &rec_len)) != AUV_FRAMING_NEED_MORE)
            if (r == AUV_FRAMING_OK)
                on_record(ctx, rec, rec_len);
    }
    return short_writes;
}

#endif
