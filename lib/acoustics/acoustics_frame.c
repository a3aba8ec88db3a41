/* Hydrophone board packets: framing, CRC, decoding and encoding. */
#include "acoustics/acoustics.h"

#include <math.h>
#include <string.h>

/* Byte layout (docs/protocols/acoustics.md). */
enum {
    P_SYNC0 = 0, P_SYNC1 = 1, P_VERSION = 2, P_LENGTH = 3, P_SEQUENCE = 4, P_FREQUENCY = 6,
    P_NPAIRS = 8, P_PAIRS = 9, PAIR_SIZE = 6, HEAD = 4, FIXED_PAYLOAD = 5, CRC_SIZE = 2,
};
#define TDOA_UNIT 1e-9 /* nanoseconds */

uint16_t acoustics_crc16(const uint8_t *data, size_t len)
{
    uint16_t crc = 0xFFFF;
    for (size_t i = 0; i < len; i++) {
        crc ^= (uint16_t)(data[i] << 8);
        for (int b = 0; b < 8; b++)
            crc = (uint16_t)(crc & 0x8000 ? (crc << 1) ^ 0x1021 : crc << 1);
    }
    return crc;
}

auv_framing_result acoustics_frame_find(const uint8_t *buf, size_t len)
{
    size_t k = 0;
    for (;;) {
        const uint8_t *p = memchr(buf + k, ACOUSTICS_SYNC0, len - k);
        if (!p)
            return auv_framing_need_more(len);
        k = (size_t)(p - buf);
        if (k + 1 >= len || buf[k + 1] == ACOUSTICS_SYNC1)
            break;
        k++;
    }
    const auv_framing_result more = auv_framing_need_more(k);
    if (len - k < P_NPAIRS + 1)
        return more;
    const uint8_t *h = buf + k;
    size_t n = h[P_LENGTH];
    size_t pairs = h[P_NPAIRS];
    if (h[P_VERSION] != ACOUSTICS_VERSION || pairs == 0 || pairs > ACOUSTICS_MAX_PAIRS ||
        n != FIXED_PAYLOAD + PAIR_SIZE * pairs)
        return auv_framing_reject(AUV_FRAMING_BAD_RECORD, k, 0);
    size_t total = HEAD + n + CRC_SIZE;
    if (len - k < total)
        return more;
    if (acoustics_crc16(h + P_VERSION, HEAD - P_VERSION + n) != auv_framing_u16le(h + HEAD + n))
        return auv_framing_reject(AUV_FRAMING_BAD_CHECKSUM, k, total);
    return auv_framing_ok(k, total);
}

int acoustics_decode(const uint8_t *pkt, size_t len, acoustics_packet *out)
{
    memset(out, 0, sizeof *out);
    if (len < P_NPAIRS + 1)
        return ACOUSTICS_DECODE_SHORT;
    if (pkt[P_VERSION] != ACOUSTICS_VERSION)
        return ACOUSTICS_DECODE_VERSION;
    size_t pairs = pkt[P_NPAIRS];
    if (pairs > ACOUSTICS_MAX_PAIRS || len < HEAD + FIXED_PAYLOAD + PAIR_SIZE * pairs + CRC_SIZE)
        return ACOUSTICS_DECODE_SHORT;
    out->sequence = (uint16_t)auv_framing_u16le(pkt + P_SEQUENCE);
    out->frequency_hz = auv_framing_u16le(pkt + P_FREQUENCY);
    out->n_pairs = (int)pairs;
    for (size_t i = 0; i < pairs; i++) {
        const uint8_t *q = pkt + P_PAIRS + PAIR_SIZE * i;
        out->a[i] = q[0];
        out->b[i] = q[1];
        out->tdoa_s[i] = (int32_t)auv_framing_u32le(q + 2) * TDOA_UNIT;
        if (q[0] >= ACOUSTICS_MAX_HYDROPHONES || q[1] >= ACOUSTICS_MAX_HYDROPHONES || q[0] == q[1])
            return ACOUSTICS_DECODE_BAD_PAIR;
    }
    return ACOUSTICS_DECODE_OK;
}

size_t acoustics_encode(const acoustics_packet *p, uint8_t *out, size_t cap)
{
    if (p->n_pairs < 1 || p->n_pairs > ACOUSTICS_MAX_PAIRS)
        return 0;
    size_t n = FIXED_PAYLOAD + PAIR_SIZE * (size_t)p->n_pairs;
    size_t total = HEAD + n + CRC_SIZE;
    if (cap < total || !(p->frequency_hz >= 0.0 && p->frequency_hz <= 65535.0))
        return 0;
    out[P_SYNC0] = ACOUSTICS_SYNC0;
    out[P_SYNC1] = ACOUSTICS_SYNC1;
    out[P_VERSION] = ACOUSTICS_VERSION;
    out[P_LENGTH] = (uint8_t)n;
    auv_framing_put_u16le(out + P_SEQUENCE, p->sequence);
    auv_framing_put_u16le(out + P_FREQUENCY, (unsigned)lround(p->frequency_hz));
    out[P_NPAIRS] = (uint8_t)p->n_pairs;
    for (int i = 0; i < p->n_pairs; i++) {
        uint8_t *q = out + P_PAIRS + PAIR_SIZE * (size_t)i;
        double ns = p->tdoa_s[i] / TDOA_UNIT;
        if (p->a[i] >= ACOUSTICS_MAX_HYDROPHONES || p->b[i] >= ACOUSTICS_MAX_HYDROPHONES ||
            !(fabs(ns) <= 2147483647.0))
            return 0;
        q[0] = p->a[i];
        q[1] = p->b[i];
        auv_framing_put_u32le(q + 2, (uint32_t)(int32_t)llround(ns));
    }
    auv_framing_put_u16le(out + HEAD + n, acoustics_crc16(out + P_VERSION, HEAD - P_VERSION + n));
    return total;
}
