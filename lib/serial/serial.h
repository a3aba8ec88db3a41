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
 *
 * One file a job, each with its part of this header: serial_line.c (opening a
 * device, termios), serial_reopen.c (losing a device and opening it again with
 * backoff), serial_replay.c (a recording at its recorded pace, or fast),
 * serial_record.c (the raw bytes to a file), serial.c (the reader that uses them
 * in a process's poll loop); serial_private.h is what the reader's files share.
 * test/unit/serial_test.c tests each against a pseudo-terminal and files.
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

/* ------------------------------------------------ the line (serial_line.c) */

/* Line settings. */
typedef struct {
    int baud;       /* one of the standard rates */
    int data_bits;  /* 5..8 */
    char parity;    /* 'N', 'E' or 'O' */
    int stop_bits;  /* 1 or 2 */
} serial_line;

/* "8N1", "7E1", "8N2": 0, or -1 when malformed. */
int serial_parse_framing(const char *text, serial_line *line);
/* One of the standard rates termios knows. */
bool serial_baud_supported(int baud);
/* Puts fd (a terminal) in raw mode with these settings: 0, or -1 with errno. */
int serial_configure(int fd, const serial_line *line);

typedef struct {
    int fd;       /* -1 when not open */
    bool is_tty;  /* a serial port or a pseudo-terminal: the line is set */
    bool is_file; /* a regular file: a recording, left blocking for the replay */
} serial_device;

enum {
    SERIAL_OPEN_OK = 0,
    SERIAL_OPEN_MISSING = -1,    /* it cannot be opened (not there, no permission) */
    SERIAL_OPEN_UNREADABLE = -2, /* opened, but not something to read (a directory) */
    SERIAL_OPEN_LINE = -3,       /* a terminal that refused the line settings */
};
/* Opens path non-blocking, read-write (read-only where writing is refused), and
 * sets a terminal's line. SERIAL_OPEN_OK, or another SERIAL_OPEN_ with the reason
 * in why ("cannot open: No such file or directory"). */
int serial_open_device(const char *path, const serial_line *line, serial_device *dev, char *why, size_t whylen);

/* ------------------------------------ reopening with backoff (serial_reopen.c) */

typedef struct {
    auv_backoff backoff;
    char last_error[256]; /* the last reason reported: the same again is not */
} serial_reopen;

void serial_reopen_init(serial_reopen *r, int64_t first_us, int64_t max_us);
/* A failure's reason: true when it differs from the last one (report it), false
 * when it is the same again (a device that stays missing is reported once). */
bool serial_reopen_report(serial_reopen *r, const char *why);
/* A failed attempt at now: the next one waits the backoff, which doubles. */
void serial_reopen_failed(serial_reopen *r, int64_t now_us);
bool serial_reopen_due(const serial_reopen *r, int64_t now_us);
/* Opened: true when after failures (a reopening, counted). Forgets the reason. */
bool serial_reopen_opened(serial_reopen *r);

/* ------------------------------------------------- replay (serial_replay.c) */

/* Paced replay does not wait longer than this between two records. */
#define SERIAL_MAX_PACE_GAP_US 5000000
/* The wait before the next record of a recording: the gap between the two
 * records' own times when both are known (>= 0), in order and at most
 * SERIAL_MAX_PACE_GAP_US apart (1 ms for two at the same time); else the
 * period of the nominal rate. */
int64_t serial_replay_gap_us(int64_t prev_time, int64_t next_time, double rate_hz);

/* ---------------------------------------------- recording (serial_record.c) */

typedef struct {
    char path[512];
    int fd; /* -1: not recording */
} serial_recorder;

/* Appends to path (created when missing): 0, or -1 with errno (not recording). */
int serial_recorder_open(serial_recorder *rec, const char *path);
/* Writes every byte: 0 (also when not recording), or -1 with errno after a
 * failed write, which stops the recording. */
int serial_recorder_write(serial_recorder *rec, const uint8_t *data, size_t n);
void serial_recorder_close(serial_recorder *rec);

/* ------------------------------------------------------- the reader (serial.c) */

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
