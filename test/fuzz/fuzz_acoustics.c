/* libFuzzer: hydrophone packet framing, decoding and re-encoding on arbitrary
 * bytes, and the direction solver (lib/acoustics, C++ with Eigen) on every
 * packet decoded: against the vehicle's array and against an array whose
 * geometry comes from the input itself (coincident, collinear, planar or
 * absurd positions, any speed of sound), since a bad configuration must give
 * "invalid", never a crash or a direction that is not a unit vector. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../unit/framer_feed.h"
#include "acoustics/acoustics.h"
#include "framing/framing.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check_solution(const acoustics_array *array, const acoustics_packet *p)
{
    acoustics_solution s;
    if (acoustics_solve(array, p, &s) != 0) {
        if (s.valid || !memchr(s.reason, 0, sizeof s.reason) || !s.reason[0])
            abort(); /* invalid must say why */
        return;
    }
    double n2 = 0;
    for (int i = 0; i < 3; i++) {
        if (!isfinite(s.direction_vehicle[i]))
            abort();
        n2 += s.direction_vehicle[i] * s.direction_vehicle[i];
    }
    if (!s.valid || fabs(n2 - 1) > 1e-6 || !isfinite(s.bearing) || !isfinite(s.elevation))
        abort();
    double world[3], bearing;
    acoustics_to_world(s.direction_vehicle, s.bearing, world, &bearing);
    if (!(bearing > -M_PI - 1e-12 && bearing <= M_PI + 1e-12))
        abort();
}

/* An array from the input's first bytes: 2 to 8 hydrophones, positions in
 * +-1.28 m at 1 cm steps, or the raw double in the bytes (NaN, inf, huge). */
static void array_from(const uint8_t *data, size_t size, acoustics_array *a)
{
    memset(a, 0, sizeof *a);
    a->n = size ? 2 + data[0] % 7 : 4;
    size_t at = 1;
    for (int h = 0; h < a->n; h++)
        for (int k = 0; k < 3; k++) {
            if (at + 8 <= size && (data[at] & 0xF0) == 0xF0) {
                memcpy(&a->position[h][k], data + at, 8);
                at += 8;
            } else {
                a->position[h][k] = at < size ? (int8_t)data[at] * 0.01 : 0;
                at++;
            }
        }
    a->speed_of_sound = at < size ? data[at] * 10.0 : 1500;
    a->max_residual_s = 5e-6;
    a->max_norm_error = 0.25;
    a->pinger_below = size > 1 && (data[1] & 1);
}

typedef struct {
    const acoustics_array *vehicle, *from_input;
} arrays;

/* A framed packet that decodes encodes back to the same bytes, and solves on both arrays. */
static void check_packet(void *ctx, const uint8_t *rec, size_t len)
{
    const arrays *a = ctx;
    acoustics_packet p;
    if (acoustics_decode(rec, len, &p) != ACOUSTICS_DECODE_OK)
        return;
    uint8_t again[ACOUSTICS_MAX_PACKET];
    size_t m = acoustics_encode(&p, again, sizeof again);
    if (m != len || memcmp(again, rec, len) != 0)
        abort();
    check_solution(a->vehicle, &p);
    check_solution(a->from_input, &p);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const acoustics_array vehicle = {
        .n = 4,
        .position = {{0.15, 0, 0}, {-0.15, 0.12, 0}, {-0.15, -0.12, 0}, {0, 0, -0.15}},
        .speed_of_sound = 1500,
        .max_residual_s = 5e-6,
        .max_norm_error = 0.25,
        .pinger_below = true,
    };
    acoustics_array from_input;
    array_from(data, size, &from_input);

    acoustics_packet p;
    if (acoustics_decode(data, size, &p) == ACOUSTICS_DECODE_OK) {
        check_solution(&vehicle, &p);
        check_solution(&from_input, &p);
    }
    static auv_framer fr;
    size_t chunk = size ? (size_t)data[0] % 23 + 1 : 1;
    arrays both = {&vehicle, &from_input};
    (void)framer_feed(&fr, acoustics_frame_find, data, size, chunk, check_packet, &both);
    return 0;
}
