/* Altimeter lines: Tritech PA500-style ASCII (`xxx.xxxm` CR LF, metres) and
 * NMEA 0183 depth sentences ($--DBT, $--DPT) with their checksum.
 *
 * Pure functions: altimeter_frame_find delimits one line and checks an NMEA
 * checksum; altimeter_decode turns a delimited line into a reading; the
 * window combines readings to reject spikes. No I/O, no globals. The formats
 * are described in docs/protocols/altimeter.md.
 */
#ifndef AUV_ALTIMETER_H
#define AUV_ALTIMETER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "framing/framing.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Longer than any line either format sends (NMEA allows 82 characters). */
#define ALTIMETER_MAX_LINE 128

/* One line, an auv_framing_fn. The record is the line without its CR LF and
 * without any bytes before it that cannot belong to a line (binary noise); an
 * NMEA sentence starts at its '$'. AUV_FRAMING_BAD_CHECKSUM: an NMEA sentence
 * whose `*hh` does not match; AUV_FRAMING_BAD_RECORD: a line too long. */
auv_framing_result altimeter_frame_find(const uint8_t *buf, size_t len);

enum altimeter_format {
    ALTIMETER_PA500 = 0,
    ALTIMETER_NMEA_DBT = 1,
    ALTIMETER_NMEA_DPT = 2,
};

enum altimeter_decode_status {
    ALTIMETER_READING = 0,  /* a value in metres */
    ALTIMETER_NO_ECHO = 1,  /* a valid record saying the sounder heard nothing (0.000m, empty field) */
    ALTIMETER_IGNORED = 2,  /* a valid NMEA sentence of another kind */
    ALTIMETER_INVALID = -1, /* not a record of either format */
};

typedef struct {
    int format;        /* enum altimeter_format */
    double metres;     /* ALTIMETER_READING */
    char talker[3];    /* NMEA talker ID, "" for PA500 */
} altimeter_reading;

/* Decodes one line as altimeter_frame_find delimits it (an NMEA checksum, when
 * present, is not checked again; a sentence without one is accepted as NMEA
 * allows). Returns enum altimeter_decode_status. */
int altimeter_decode(const uint8_t *line, size_t len, altimeter_reading *out);

/* The NMEA checksum: XOR of the characters between '$' and '*'. */
uint8_t altimeter_nmea_checksum(const uint8_t *body, size_t len);

/* Spike rejection: the median of the last `size` readings. */
#define ALTIMETER_MAX_WINDOW 32
typedef struct {
    double values[ALTIMETER_MAX_WINDOW];
    int size;   /* configured length, 1..ALTIMETER_MAX_WINDOW */
    int count;  /* readings held, up to size */
    int next;   /* ring position */
} altimeter_window;

void altimeter_window_init(altimeter_window *w, int size); /* size clamped into 1..MAX */
/* Adds a reading and returns the median of those held (the mean of the middle two when even). */
double altimeter_window_add(altimeter_window *w, double metres);
void altimeter_window_clear(altimeter_window *w);

#ifdef __cplusplus
}
#endif
#endif
