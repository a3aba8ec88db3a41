/* The hydrophone board: its packet of pairwise arrival-time differences, and
 * the pinger's direction solved from them.
 *
 * Framing and decoding (acoustics_frame_find, acoustics_decode, and
 * acoustics_encode for simulators and tests) are pure C; the direction solver
 * (acoustics_solve) is least squares over all pairs with Eigen. The packet is
 * defined in docs/protocols/acoustics.md.
 */
#ifndef AUV_ACOUSTICS_H
#define AUV_ACOUSTICS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "framing/framing.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ACOUSTICS_SYNC0 0xA5u
#define ACOUSTICS_SYNC1 0x5Au
#define ACOUSTICS_VERSION 1u
#define ACOUSTICS_MAX_HYDROPHONES 8
#define ACOUSTICS_MAX_PAIRS 28 /* every pair of 8 */
#define ACOUSTICS_MAX_PACKET (4 + 5 + 6 * ACOUSTICS_MAX_PAIRS + 2)

typedef struct {
    uint16_t sequence;
    double frequency_hz;
    int n_pairs;
    uint8_t a[ACOUSTICS_MAX_PAIRS], b[ACOUSTICS_MAX_PAIRS]; /* hydrophone indices */
    double tdoa_s[ACOUSTICS_MAX_PAIRS]; /* arrival at b minus arrival at a, seconds */
} acoustics_packet;

/* One packet, an auv_framing_fn: sync A5 5A, version, length, payload, CRC-16. */
auv_framing_result acoustics_frame_find(const uint8_t *buf, size_t len);

/* CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF, no reflection). */
uint16_t acoustics_crc16(const uint8_t *data, size_t len);

enum acoustics_decode_status {
    ACOUSTICS_DECODE_OK = 0,
    ACOUSTICS_DECODE_SHORT = -1,     /* not a whole packet */
    ACOUSTICS_DECODE_VERSION = -2,   /* a version this decoder does not know */
    ACOUSTICS_DECODE_BAD_PAIR = -3,  /* an index beyond 7, or a pair of one hydrophone with itself */
};

/* Decodes one framed packet (the CRC is not checked again). */
int acoustics_decode(const uint8_t *pkt, size_t len, acoustics_packet *out);

/* Writes p as a packet into out (ACOUSTICS_MAX_PACKET bytes suffice);
 * returns its length, or 0 when p cannot be encoded (too many pairs, an
 * index beyond 7, a time difference beyond +-2.1 s). */
size_t acoustics_encode(const acoustics_packet *p, uint8_t *out, size_t cap);

/* The array, from the configuration. */
typedef struct {
    int n;                                           /* hydrophones */
    double position[ACOUSTICS_MAX_HYDROPHONES][3];   /* vehicle frame, metres (x forward, y left, z up) */
    double speed_of_sound;                           /* m/s */
    double max_residual_s;     /* a fit worse than this (RMS) is inconsistent */
    double max_norm_error;     /* |u| of the unconstrained fit must be within 1 +- this */
    bool pinger_below;         /* a planar array cannot tell above from below: pick below */
} acoustics_array;

typedef struct {
    bool valid;
    char reason[96];            /* why not valid */
    double direction_vehicle[3]; /* unit vector toward the pinger */
    double bearing;             /* atan2(y, x) in the vehicle frame: counter-clockwise from forward */
    double elevation;           /* positive up */
    double residual_s;          /* RMS of the fit over all pairs */
} acoustics_solution;

/* Solves the far-field direction: for each pair, (p_b - p_a) . u = -c tdoa_ab,
 * least squares over all pairs, u of unit length. Returns 0 when valid, -1
 * with out->reason when the packet is inconsistent with the array. */
int acoustics_solve(const acoustics_array *array, const acoustics_packet *p, acoustics_solution *out);

/* The vehicle-frame direction rotated into the world frame by the vehicle's
 * heading (radians, counter-clockwise from world +x); world_bearing is
 * atan2 of the world direction, wrapped to (-pi, pi]. */
void acoustics_to_world(const double direction_vehicle[3], double heading, double world[3],
                        double *world_bearing);

#ifdef __cplusplus
}
#endif
#endif
