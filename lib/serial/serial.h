/* Device input for the sensor processes: a serial port, a pseudo-terminal or
 * a regular file, read into a protocol's framer.
 *
 * - Opening: a terminal (serial port or pty) gets raw mode and the line
 *   settings of the configuration (baud, framing "8N1"/"7E1"/...); a regular
 *   file is a recording to replay, at the recorded pace (the protocol's own
 *   timestamps, else the nominal rate) or as fast as possible.
 * - Every raw byte read can be written to an output file, so a run can be
 *   replayed exactly.
 * - A device that fails to open, reports EOF or EIO (a pty whose master went
 *   away, an unplugged USB adapter) is closed and reopened with a doubling
 *   backoff; each failure goes to the shared error log with the device and
 *   the reason.
 *
 * Configuration keys, in the process's section: device (required), baud,
 * framing, output, replay ("paced" or "fast"), replay_rate (records/s).
 */
#ifndef AUV_SERIAL_H
#define AUV_SERIAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "framing/framing.h"
#include "backoff/backoff.h"
#include "proc/proc.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Line settings. */
typedef struct {
    int baud;       /* one of the standard rates */
    int data_bits;  /* 5..8 */
    char parity;    /* 'N', 'E' or 'O' */
    int stop_bits;  /* 1 or 2 */
} serial_line;

/* "8N1", "7E1", "8N2": 0, or -1 when malformed. */
int serial_parse_framing(const char *text, serial_line *line);
/* Puts fd (a terminal) in raw mode with these settings: 0, or -1 with errno. */
int serial_configure(int fd, const serial_line *line);

typedef struct serial_reader serial_reader;

typedef struct {
    const char *section;      /* configuration section and log prefix: "dvl" */
    auv_framing_fn find;        /* the protocol's frame finder */
    /* Every framer event but NEED_MORE: records (OK) and rejections. */
    void (*on_record)(void *user, int status, const uint8_t *rec, size_t len);
    /* After each successful open (e.g. to send a start command); may be NULL. */
    void (*on_open)(void *user, serial_reader *r);
    /* The time a record was made (utime), for paced replay; NULL or -1: unknown.
     * Called once per record of a replay, before on_record gets the same bytes at
     * the same address, with no other record in between: what it decoded may be
     * kept for that on_record (each record decoded once). */
    int64_t (*record_time)(void *user, const uint8_t *rec, size_t len);
    void *user;
    int default_baud;
    double default_rate_hz;   /* paced replay without timestamps */
} serial_reader_spec;

/* Reads the configuration and opens the device (or schedules the retry when
 * it is not there yet). NULL only when the configuration is unusable (no
 * device, a bad framing), after logging why. */
serial_reader *serial_reader_start(auv_proc *p, const serial_reader_spec *spec);
void serial_reader_free(serial_reader *r);

/* Writes to the device (a terminal only); 0, or -1 after logging why. */
int serial_reader_send(serial_reader *r, const void *data, size_t len);
/* A record the framer accepted but the decoder rejects: counted with the
 * framer's bad records and logged (rate-limited) with the device. */
void serial_reader_reject(serial_reader *r, const char *what);
const char *serial_reader_device(const serial_reader *r);
bool serial_reader_is_terminal(const serial_reader *r);
bool serial_reader_is_open(const serial_reader *r);
/* The device is a regular file: a recording being replayed. */
bool serial_reader_is_recording(const serial_reader *r);
/* A regular file read to its end. */
bool serial_reader_finished(const serial_reader *r);
const auv_framer *serial_reader_framer(const serial_reader *r);

#ifdef __cplusplus
}
#endif
#endif
