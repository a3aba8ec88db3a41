/* The simulator's parts put together: the world, its devices, the truth, and
 * the clock that advances them. */
#ifndef AUV_SIM_SIM_H
#define AUV_SIM_SIM_H

#include <stdbool.h>
#include <stdint.h>

#include "acoustics_device.h"
#include "altimeter_device.h"
#include "rendered_cameras.h"
#include "dac_server.h"
#include "devices_file.h"
#include "dvl_device.h"
#include "faults.h"
#include "proc/proc.h"
#include "world.h"

typedef struct sim_ctx {
    auv_proc *proc;
    sim_world world;
    sim_dvl dvl;
    sim_altimeter altimeter;
    sim_acoustics acoustics;
    sim_dac dac;
    sim_cameras *cameras;
    void *camera_cmd_sub;       /* auv_camera_cmd_t_subscription_t, released at teardown */
    uint32_t seed;
    int64_t start_utime;        /* clock time of world time 0 */
    double truth_period, next_truth;
    double max_lag;             /* s of simulated time the loop may fall behind before it skips */
    int64_t *steps, *skipped_us;
    int64_t *dvl_ensembles, *altimeter_lines, *pings, *modbus_requests, *markers_dropped, *frames, *frames_skipped;
    sim_device_entry devices[8];
    size_t n_devices;
    sim_faults faults;
    void *fault_sub;            /* auv_sim_fault_t_subscription_t */
} sim_ctx;

/* Builds everything from the process's configuration and writes the devices
 * file. 0, or -1 with the reason logged. */
int sim_setup(sim_ctx *s, auv_proc *p);
void sim_teardown(sim_ctx *s);

/* Watches the DVL's line for commands and the Modbus server for clients, in the
 * process's poll loop (again after a fault closed them). */
void sim_watch_dvl(sim_ctx *s);
void sim_watch_dac(sim_ctx *s);

/* The DAC's outputs changed: thrust from the analog outputs, a marker for a dropper pulse. */
void sim_apply_outputs(sim_ctx *s);

/* Advances the world to the clock time `until_utime` in fixed steps, the devices
 * producing what falls due at each step. */
void sim_advance(sim_ctx *s, int64_t until_utime);
/* The simulator's timer: serves the Modbus requests waiting, then advances to now. */
void sim_tick(sim_ctx *s);

/* Runs `seconds` of simulated time as fast as the machine allows (no waiting on
 * the clock), for the benchmark; returns the wall seconds it took. */
double sim_free_run(sim_ctx *s, double seconds);

#endif
