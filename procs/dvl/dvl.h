/* The dvl process's work: ensembles in, DVL and STATE out, with DEPTH and
 * ALTIMETER as inputs to the state. */
#ifndef AUV_DVL_PROC_H
#define AUV_DVL_PROC_H

#include <stdbool.h>
#include <stdint.h>

#include <auv_altitude_t.h>
#include <auv_depth_t.h>
#include "clock/clock.h"
#include "nav/nav.h"
#include "pd0/pd0.h"
#include "proc/proc.h"

#include <auv_tick_t.h>
#include <auv_vehicle_state_t.h>
#include "serial/serial.h"

typedef struct {
    auv_proc *p;
    serial_reader *reader;
    nav_state nav;
    const char *start_command;
    int64_t depth_timeout_us, altitude_timeout_us;
    /* the last DVL sample */
    bool have_ensemble;
    pd0_ensemble last;
    int64_t last_utime;
    /* The record record_time decoded for pacing a replay, kept for its on_record. */
    const uint8_t *decoded_rec;
    size_t decoded_len;
    pd0_ensemble decoded;
    int decoded_status;
    /* Dead reckoning runs on the samples' own time: the instrument's clock when a
     * recording is replayed (fast or paced); live, the instrument's clock carried
     * onto ours (ensembles read in one batch keep their spacing, or the yaw rate,
     * and with it the lever-arm correction, would be a difference over
     * microseconds), or the arrival time when the ensembles have no clock.
     * nav_offset is sample time minus clock time at the last sample, to age the
     * estimate. */
    auv_device_clock instrument_clock;
    int64_t nav_offset;
    double dvl_altitude;
    /* inputs from other processes */
    auv_depth_t depth;
    int64_t depth_received; /* when it came, this clock (auv_clock_fresh) */
    bool have_depth;
    auv_altitude_t altitude;
    int64_t altitude_received;
    bool have_altitude;
    nav_rate altitude_rate;
    int64_t last_state_utime;
    bool position_was_valid;  /* in the last STATE: a change is reported */
    auv_depth_t_subscription_t *sub_depth;
    auv_altitude_t_subscription_t *sub_altitude;
    /* A restarted dvl takes up the position its previous run last published, as the
     * behavior's TICK restates it (LCM keeps no messages for a late subscriber). */
    auv_tick_t_subscription_t *sub_prior;
    double resume_window_us;
    int64_t resume_deadline;  /* no STATE of our own before it, so the TICKs still carry the old one */
    int64_t *c_ensembles, *c_undecodable, *c_incomplete, *c_state;
} dvl_proc;

/* Reads the configuration, opens the device, subscribes and adds the timer. 0, or -1. */
int dvl_proc_init(dvl_proc *d, auv_proc *p);
void dvl_proc_fini(dvl_proc *d);

#endif
