/* libFuzzer: altimeter line framing and decoding, and the window, on arbitrary bytes. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "../unit/framer_feed.h"
#include "altimeter/altimeter.h"
#include "framing/framing.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* A framed line is no longer than a line may be; a reading is a distance, into the window. */
static void check_line(void *ctx, const uint8_t *rec, size_t len)
{
    altimeter_window *w = ctx;
    altimeter_reading r;
    if (len > ALTIMETER_MAX_LINE)
        abort();
    if (altimeter_decode(rec, len, &r) == ALTIMETER_READING) {
        if (!isfinite(r.metres) || r.metres < 0)
            abort();
        (void)altimeter_window_add(w, r.metres);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    altimeter_reading r;
    (void)altimeter_decode(data, size, &r);
    static auv_framer fr;
    altimeter_window w;
    altimeter_window_init(&w, size ? data[0] % 8 : 1);
    size_t chunk = size ? (size_t)data[size - 1] % 17 + 1 : 1;
    (void)framer_feed(&fr, altimeter_frame_find, data, size, chunk, check_line, &w);
    return 0;
}
