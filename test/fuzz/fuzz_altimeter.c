/* libFuzzer: altimeter line framing and decoding, and the window, on arbitrary bytes. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "altimeter/altimeter.h"
#include "framing/framing.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    altimeter_reading r;
    (void)altimeter_decode(data, size, &r);
    static auv_framer fr;
    auv_framer_init(&fr, altimeter_frame_find);
    altimeter_window w;
    altimeter_window_init(&w, size ? data[0] % 8 : 1);
    size_t at = 0, chunk = size ? (size_t)data[size - 1] % 17 + 1 : 1;
    while (at < size) {
        size_t n = size - at < chunk ? size - at : chunk;
        at += auv_framer_write(&fr, data + at, n);
        const uint8_t *rec;
        size_t len;
        int st;
        while ((st = auv_framer_next(&fr, &rec, &len)) != AUV_FRAMING_NEED_MORE) {
            if (st != AUV_FRAMING_OK)
                continue;
            if (len > ALTIMETER_MAX_LINE)
                abort();
            if (altimeter_decode(rec, len, &r) == ALTIMETER_READING) {
                if (!isfinite(r.metres) || r.metres < 0)
                    abort();
                (void)altimeter_window_add(&w, r.metres);
            }
        }
    }
    return 0;
}
