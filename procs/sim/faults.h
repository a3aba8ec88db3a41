/* Fault injection for the fault tests (docs/simulator.md, "Fault injection"):
 * on SIM_FAULT the simulator stops its Modbus server, sends garbage, cuts a
 * record short, closes a serial line or takes the DVL's bottom lock away, and
 * undoes it when the fault's time is up. The world's truth is unaffected.
 *
 * Faults act on the devices they are given and know nothing of the simulator
 * around them: what the simulator must do when a device changed (apply the DAC's
 * outputs, watch a reopened line, rewrite the devices file) it does in the
 * `changed` callback, called at the moment it happens. */
#ifndef AUV_SIM_FAULTS_H
#define AUV_SIM_FAULTS_H

#include <stdint.h>

#include <auv_sim_fault_t.h>
#include "dac_server.h"
#include "dvl_device.h"
#include "noise.h"
#include "proc/proc.h"
#include "pty_device.h"

enum { SIM_FAULT_LINES = 3 }; /* dvl, altimeter, acoustics */

/* What changed, for the callback. */
enum {
    SIM_FAULT_DAC_STOPPED, /* the Modbus server went down: its outputs are zero */
    SIM_FAULT_DAC_BACK,    /* it listens again: watch it */
    SIM_FAULT_LINE_BACK,   /* a closed serial line reopened on a new pseudo-terminal */
};
typedef void (*sim_fault_changed_fn)(void *user, int what);

typedef struct {
    auv_proc *proc;
    sim_dac *dac;
    sim_dvl *dvl;
    sim_pty *lines[SIM_FAULT_LINES];       /* by SIM_FAULT device name, in the order above */
    sim_fault_changed_fn changed;
    void *user;
    double dac_back_at;                    /* simulated time the Modbus server returns; < 0: it is up */
    double reopen_at[SIM_FAULT_LINES];     /* simulated time a closed line reopens; < 0: open */
    sim_noise *noise;                      /* the garbage's bytes */
    int64_t *injected;                     /* heartbeat counter */
} sim_faults;

/* f's proc, dac, dvl, lines, changed and user are set by the caller first. */
void sim_faults_init(sim_faults *f, uint32_t seed);
void sim_faults_free(sim_faults *f);
/* Applies one SIM_FAULT at simulated time `now` (the world brought up to it). */
void sim_faults_inject(sim_faults *f, const auv_sim_fault_t *msg, double now);
/* Ends the faults whose time is up (called as the world advances). */
void sim_faults_update(sim_faults *f, double now);

#endif
