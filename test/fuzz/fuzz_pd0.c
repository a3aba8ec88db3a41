/* libFuzzer: PD0 framing and decoding on arbitrary bytes, whole and through the stream buffer. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../unit/framer_feed.h"
#include "framing/framing.h"
#include "pd0/pd0.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check(const uint8_t *buf, size_t len)
{
    auv_framing_result f = pd0_frame_find(buf, len);
    if (f.consumed > len || f.garbage > f.consumed)
        abort();
    if (f.status == AUV_FRAMING_OK) {
        if (f.start + f.length > len || f.consumed != f.start + f.length)
            abort();
        pd0_ensemble e;
        if (pd0_decode(buf + f.start, f.length, &e) == PD0_DECODE_OK)
            (void)pd0_bottom_lock(&e);
    }
}

static void decode_record(void *ctx, const uint8_t *rec, size_t len)
{
    (void)ctx;
    pd0_ensemble e;
    (void)pd0_decode(rec, len, &e);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    check(data, size);
    /* The decoder alone, on bytes no framer vetted. */
    pd0_ensemble e;
    (void)pd0_decode(data, size, &e);
    /* In uneven chunks through the framer, as a device delivers them. */
    static auv_framer fr;
    size_t chunk = size ? (size_t)data[0] % 61 + 1 : 1;
    (void)framer_feed(&fr, pd0_frame_find, data, size, chunk, decode_record, NULL);
    return 0;
}
