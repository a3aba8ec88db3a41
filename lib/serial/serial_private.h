/* The serial reader's parts, shared by its files and by nothing else:
 * serial.c (configuration, reading, framing, counting), serial_reopen.c (losing
 * the device and opening it again), serial_replay.c (a recording at its pace). */
#ifndef AUV_SERIAL_PRIVATE_H
#define AUV_SERIAL_PRIVATE_H

#include <sys/types.h>

#include "serial/serial.h"

#define RETRY_TICK_US 100000
#define FAST_TICK_US 1000
#define FAST_RECORDS_PER_TICK 64

struct serial_reader {
    serial_reader_spec spec;
    auv_proc *p;
    char device[512];
    serial_line line;
    bool fast;
    double rate_hz;
    int fd;
    bool is_tty, is_file, finished;
    serial_reopen reopen;
    serial_recorder recorder;
    int retry_timer, replay_timer;
    /* paced replay: the next record, held until it is due */
    uint8_t *held;
    size_t held_len;
    bool have_held;
    int64_t held_time;
    int64_t last_reject_log, rejects_unlogged;
    int64_t last_garbage_log, garbage_unlogged; /* bytes skipped since the last report */
    int64_t *c_records, *c_bad_checksums, *c_bad_records, *c_garbage, *c_reopens, *c_open_failures;
    auv_framer framer; /* last: large */
};

/* serial.c */
/* Reads what is there: -1 when the device is gone (handled), 0 at EOF of a file, else bytes. */
ssize_t serial_reader_read(serial_reader *r);
/* Counts a framer event (and logs a rejection). */
void serial_reader_count(serial_reader *r, int status);
/* Bytes the framer skipped, counted and reported. */
void serial_reader_count_garbage(serial_reader *r, uint64_t bytes);
/* Live input: starts watching the open device. 0, or -1. */
int serial_reader_watch(serial_reader *r);

/* serial_reopen.c */
void serial_reader_device_error(serial_reader *r, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* The device is gone: close it, forget partial input, retry after the backoff. */
void serial_reader_lost(serial_reader *r, const char *why);
void serial_reader_close_device(serial_reader *r);
void serial_reader_try_open(serial_reader *r);
void serial_reader_on_retry_tick(auv_proc *p, void *user);

/* serial_replay.c */
void serial_reader_start_replay(serial_reader *r);

#endif
