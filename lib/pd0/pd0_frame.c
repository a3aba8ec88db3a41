/* PD0 framing: where an ensemble starts, how long it is, whether its checksum holds. */
#include "pd0/pd0.h"

#include <string.h>

#define HEADER_ID 0x7Fu

uint16_t pd0_checksum(const uint8_t *buf, size_t len)
{
    uint32_t sum = 0;
    for (size_t i = 0; i < len; i++)
        sum += buf[i];
    return (uint16_t)sum;
}

auv_framing_result pd0_frame_find(const uint8_t *buf, size_t len)
{
    size_t k = 0;
    for (;;) {
        const uint8_t *p = memchr(buf + k, HEADER_ID, len - k);
        if (!p)
            return auv_framing_need_more(len);
        k = (size_t)(p - buf);
        if (k + 1 >= len)
            return auv_framing_need_more(k); /* a lone 7F at the end may begin a header */
        if (buf[k + 1] == HEADER_ID)
            break;
        k++;
    }
    /* Header: 7F 7F, u16 byte count (checksum excluded), spare, number of
     * data types, then one u16 offset per data type. */
    if (len - k < 6)
        return auv_framing_need_more(k);
    const uint8_t *h = buf + k;
    size_t nbytes = auv_framing_u16le(h + 2);
    size_t ntypes = h[5];
    size_t header_len = 6 + 2 * ntypes;
    if (ntypes == 0 || ntypes > PD0_MAX_DATA_TYPES || nbytes < header_len + 2)
        return auv_framing_reject(AUV_FRAMING_BAD_RECORD, k, 0);
    if (len - k < header_len + 2)
        return auv_framing_need_more(k);
    /* The fixed leader comes right after the offsets; every block starts
     * inside the ensemble. These reject most false syncs before waiting for
     * a byte count that may be tens of kilobytes of garbage. */
    if (auv_framing_u16le(h + 6) != header_len
        || auv_framing_u16le(h + header_len) != PD0_ID_FIXED_LEADER)
        return auv_framing_reject(AUV_FRAMING_BAD_RECORD, k, 0);
    for (size_t i = 0; i < ntypes; i++) {
        size_t off = auv_framing_u16le(h + 6 + 2 * i);
        if (off < header_len || off + 2 > nbytes)
            return auv_framing_reject(AUV_FRAMING_BAD_RECORD, k, 0);
    }
    if (len - k < nbytes + 2)
        return auv_framing_need_more(k);
    if (pd0_checksum(h, nbytes) != auv_framing_u16le(h + nbytes))
        return auv_framing_reject(AUV_FRAMING_BAD_CHECKSUM, k, nbytes + 2);
    return auv_framing_ok(k, nbytes + 2);
}
