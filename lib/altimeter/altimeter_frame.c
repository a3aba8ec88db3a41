/* Altimeter framing: one line, and the NMEA checksum when there is one. */
#include "altimeter/altimeter.h"

#include <string.h>

static bool line_char(uint8_t c)
{
    return (c >= 0x20 && c <= 0x7E) || c == '\r';
}

static int hexval(uint8_t c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    return -1;
}

uint8_t altimeter_nmea_checksum(const uint8_t *body, size_t len)
{
    uint8_t x = 0;
    for (size_t i = 0; i < len; i++)
        x ^= body[i];
    return x;
}

auv_framing_result altimeter_frame_find(const uint8_t *buf, size_t len)
{
    auv_framing_result r = {AUV_FRAMING_NEED_MORE, 0, 0, 0, 0};
    /* Skip line feeds and bytes no line holds. */
    size_t start = 0;
    while (start < len && (buf[start] == '\n' || !line_char(buf[start])))
        start++;
    const uint8_t *nl = memchr(buf + start, '\n', len - start);
    size_t end = nl ? (size_t)(nl - buf) : len;
    /* Noise inside the line, before its text, is dropped too. */
    for (size_t i = end; i > start; i--)
        if (!line_char(buf[i - 1])) {
            start = i;
            break;
        }
    if (!nl) {
        if (len - start > ALTIMETER_MAX_LINE) {
            r.status = AUV_FRAMING_BAD_RECORD;
            r.start = start;
            r.consumed = r.garbage = len;
            return r;
        }
        r.consumed = r.garbage = start;
        return r;
    }
    size_t stop = end; /* without CR */
    while (stop > start && buf[stop - 1] == '\r')
        stop--;
    /* An NMEA sentence starts at its '$': what comes before it on the line is noise. */
    const uint8_t *dollar = memchr(buf + start, '$', stop - start);
    if (dollar)
        start = (size_t)(dollar - buf);
    r.start = start;
    r.length = stop - start;
    r.consumed = end + 1;
    r.garbage = start; /* everything before the record's first byte */
    if (r.length > ALTIMETER_MAX_LINE) {
        r.status = AUV_FRAMING_BAD_RECORD;
        r.garbage = r.consumed;
        return r;
    }
    r.status = AUV_FRAMING_OK;
    if (dollar) {
        const uint8_t *star = memchr(buf + start, '*', r.length);
        if (star) {
            size_t body = (size_t)(star - buf) - start - 1;
            size_t tail = r.length - 1 - body - 1; /* characters after '*' */
            int hi = tail >= 2 ? hexval(star[1]) : -1, lo = tail >= 2 ? hexval(star[2]) : -1;
            if (hi < 0 || lo < 0 || tail != 2 ||
                altimeter_nmea_checksum(buf + start + 1, body) != (uint8_t)(hi << 4 | lo))
                r.status = AUV_FRAMING_BAD_CHECKSUM;
        }
    }
    return r;
}
