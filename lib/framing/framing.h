/* Framing of device byte streams: one result type for every protocol's
 * frame finder, and a fixed buffer that accumulates reads and hands out
 * records (gpsd's packet layer in small).
 *
 * A frame finder is a pure function: given the bytes received so far, it
 * says where the next record is and how many bytes the caller may drop.
 * Each protocol module (pd0, altimeter, acoustics) provides one; this module
 * only carries the bytes. No allocation, no I/O.
 *
 * Names: auv_framing_* for the finders' results and types, auv_framer for the
 * buffer; a "frame" elsewhere in the project is a camera's image.
 */
#ifndef AUV_FRAMING_H
#define AUV_FRAMING_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

enum auv_framing_status {
    AUV_FRAMING_NEED_MORE = 0,    /* no complete record yet: drop `consumed` bytes, read more */
    AUV_FRAMING_OK = 1,           /* a record at buf + start, `length` bytes */
    AUV_FRAMING_BAD_CHECKSUM = 2, /* a well-formed record whose checksum is wrong */
    AUV_FRAMING_BAD_RECORD = 3,   /* a record start followed by something impossible */
};

typedef struct {
    int status;      /* enum auv_framing_status */
    size_t start;    /* offset of the record (or of the rejected candidate) in buf */
    size_t length;   /* OK and BAD_CHECKSUM: bytes of the record */
    size_t consumed; /* bytes the caller drops from the front of buf before the next call */
    size_t garbage;  /* bytes among those that belonged to no record */
} auv_framing_result;

typedef auv_framing_result (*auv_framing_fn)(const uint8_t *buf, size_t len);

/* The results a frame finder gives, each with the bytes it lets the caller
 * drop. No complete record yet: the first `drop` bytes hold none (garbage). */
static inline auv_framing_result auv_framing_need_more(size_t drop)
{
    auv_framing_result r = {AUV_FRAMING_NEED_MORE, drop, 0, drop, drop};
    return r;
}

/* The candidate record at k (`length` bytes when known, else 0) is rejected
 * with status: the scan resumes one byte later, so a real record that starts
 * inside the candidate is still found. */
static inline auv_framing_result auv_framing_reject(int status, size_t k, size_t length)
{
    auv_framing_result r = {status, k, length, k + 1, k + 1};
    return r;
}

/* A record of `length` bytes at k; the k bytes before it were garbage. */
static inline auv_framing_result auv_framing_ok(size_t k, size_t length)
{
    auv_framing_result r = {AUV_FRAMING_OK, k, length, k + length, k};
    return r;
}

/* A record's fields in its protocol's byte order: the project's one copy of each
 * reader and writer (a writer stores the low bits of v). */

/* A record's 16-bit little-endian field at p (PD0 and the hydrophone board
 * both send their fields low byte first). */
static inline unsigned auv_framing_u16le(const uint8_t *p)
{
    return (unsigned)p[0] | (unsigned)p[1] << 8;
}

/* 32-bit little-endian: the hydrophone board's time differences. */
static inline uint32_t auv_framing_u32le(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* 16-bit little-endian writes: PD0 ensembles and hydrophone packets (the simulator's side). */
static inline void auv_framing_put_u16le(uint8_t *p, unsigned v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

/* 32-bit little-endian writes: PD0's 32-bit fields, the hydrophone board's time differences. */
static inline void auv_framing_put_u32le(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

/* 16-bit big-endian: JPEG's segment lengths and frame sizes. */
static inline unsigned auv_framing_u16be(const uint8_t *p)
{
    return (unsigned)p[0] << 8 | (unsigned)p[1];
}

/* 16-bit big-endian writes: the DAC journal's records (Modbus sends high byte first). */
static inline void auv_framing_put_u16be(uint8_t *p, unsigned v)
{
    p[0] = (uint8_t)(v >> 8);
    p[1] = (uint8_t)v;
}

/* 32-bit big-endian: LCM's log file format (its events' lengths), the journal's timers, PNG's header. */
static inline uint32_t auv_framing_u32be(const uint8_t *p)
{
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | (uint32_t)p[3];
}

/* 32-bit big-endian writes: the journal's records (as LCM's log format) and a signed command's message. */
static inline void auv_framing_put_u32be(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v >> 24);
    p[1] = (uint8_t)(v >> 16);
    p[2] = (uint8_t)(v >> 8);
    p[3] = (uint8_t)v;
}

/* 64-bit big-endian: LCM's log file format (an event's number and timestamp). */
static inline uint64_t auv_framing_u64be(const uint8_t *p)
{
    return (uint64_t)auv_framing_u32be(p) << 32 | auv_framing_u32be(p + 4);
}

/* 64-bit big-endian writes: LCM's log file format (an event's number) and a signed command's message. */
static inline void auv_framing_put_u64be(uint8_t *p, uint64_t v)
{
    auv_framing_put_u32be(p, (uint32_t)(v >> 32));
    auv_framing_put_u32be(p + 4, (uint32_t)v);
}

/* Larger than the largest record of any protocol here (a PD0 ensemble is at
 * most 65537 bytes), with room for one read. */
#define AUV_FRAMING_BUFFER (65537u + 8192u)

typedef struct {
    auv_framing_fn find;
    uint8_t buf[AUV_FRAMING_BUFFER];
    size_t len;
    size_t pending;   /* bytes of the record handed out last, dropped at the next call */
    /* counters since init */
    uint64_t records, bad_checksums, bad_records, garbage_bytes;
} auv_framer;

void auv_framer_init(auv_framer *f, auv_framing_fn find);
/* Where to read into, and how much fits; then auv_framer_push(n) after a read of n bytes. */
uint8_t *auv_framer_tail(auv_framer *f);
size_t auv_framer_space(auv_framer *f);
void auv_framer_push(auv_framer *f, size_t n);
/* Copies up to len bytes in; returns how many fit (all of them after each
 * auv_framer_next has returned AUV_FRAMING_NEED_MORE once). */
size_t auv_framer_write(auv_framer *f, const uint8_t *data, size_t len);
/* The next event. AUV_FRAMING_OK: *rec and *rec_len give the record, valid until
 * the next call. AUV_FRAMING_BAD_CHECKSUM and AUV_FRAMING_BAD_RECORD are reported
 * (and counted) one at a time, *rec pointing at the rejected bytes.
 * AUV_FRAMING_NEED_MORE: read more. */
int auv_framer_next(auv_framer *f, const uint8_t **rec, size_t *rec_len);
/* Forgets buffered bytes (after the device was reopened); counters stay. */
void auv_framer_reset(auv_framer *f);

/* Reads a whole file through the framer, calling on_event for every event
 * but NEED_MORE, with the file offset of the record. Returns 0, or -1 with
 * errno on a read error. Bytes left at the end (a partial record) stay in
 * f->len for the caller to report. */
typedef void (*auv_framing_event_fn)(void *ctx, int status, const uint8_t *rec, size_t len,
                                   uint64_t offset);
int auv_framer_read_file(auv_framer *f, FILE *in, auv_framing_event_fn on_event, void *ctx);

#ifdef __cplusplus
}
#endif
#endif
