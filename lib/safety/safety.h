/* The vehicle's safety inputs and its arming state (docs/config/safety.md,
 * docs/running.md "Arming").
 *
 *   the decoder   the kill switch, mission switch and leak sensor (discrete inputs of the
 *                 DAC module, dac_in_t.digital_in) and the battery (an analog input), as
 *                 the `safety` section lays them out: the one place the bits are read, by
 *                 the arming process, the dac process's kill interlock and the preflight;
 *                 the encoder is its inverse, for the simulator that serves them;
 *   the machine   disarmed, armed, countdown, running, ended, aborted, killed: the
 *                 transitions, each with its reason (auv_arming_*), pure, clock times in
 *                 microseconds given by the caller.
 */
#ifndef AUV_SAFETY_H
#define AUV_SAFETY_H

#include <auv_dac_in_t.h>

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct auv_safety_config {
    int kill_input, mission_input, leak_input; /* discrete inputs DIi */
    int kill_level;        /* the level (0 or 1) that means the kill switch is pulled: 0 */
    int mission_level;     /* ... the mission switch is on: 1 */
    int leak_level;        /* ... the leak sensor is wet: 1 */
    int battery_channel;   /* analog input AIi of the battery's divider: 14 */
    double battery_scale;  /* battery volts per input volt: 4 */
    double battery_warn, battery_surface; /* V: an event below the first, abort and surface below the second */
    double battery_hold;   /* s the battery must stay below a level before it counts (a thrust sag passes) */
    double countdown;      /* s from the mission switch to running: 5 */
    bool restart_on_rearm; /* after a kill, re-arming restarts the mission from the start */
    double input_timeout;  /* s without a reading after which the inputs are unknown: 0.5 */
} auv_safety_config;

void auv_safety_defaults(auv_safety_config *s);
struct auv_config;
/* The `safety` section, each key defaulting as above; n_discrete, n_inputs: the module's
 * (dac map), which the inputs must lie in. 0, or -1 with the problem in err. */
int auv_safety_load(auv_safety_config *s, const struct auv_config *cfg, int n_discrete, int n_inputs, char *err,
                    size_t errlen);

typedef struct auv_safety_inputs {
    bool known;            /* read from the module (connected); otherwise the rest is not meaningful */
    bool kill_pulled, mission_on, leak;
    double battery_voltage; /* NaN when the module did not give the channel */
} auv_safety_inputs;

/* The inputs as a DAC_IN message gives them. */
void auv_safety_decode(const auv_safety_config *s, const auv_dac_in_t *in, auv_safety_inputs *out);
/* The discrete-input bits that read as these states (the simulator's side). */
int auv_safety_encode(const auv_safety_config *s, bool kill_pulled, bool mission_on, bool leak);
/* The analog input's volts that read as this battery voltage. */
double auv_safety_battery_input_volts(const auv_safety_config *s, double battery_volts);

/* The states: arming_t's constants. */
enum {
    AUV_ARMING_DISARMED = 0,
    AUV_ARMING_ARMED = 1,
    AUV_ARMING_COUNTDOWN = 2,
    AUV_ARMING_RUNNING = 3,
    AUV_ARMING_ENDED = 4,
    AUV_ARMING_ABORTED = 5,
    AUV_ARMING_KILLED = 6,
};
/* "disarmed", ..., "killed"; "unknown" for anything else. */
const char *auv_arming_state_name(int state);

typedef struct auv_arming {
    auv_safety_config cfg;
    int state;
    char reason[200];
    int64_t since;               /* when the state was entered */
    auv_safety_inputs inputs;    /* as last given */
    int64_t battery_warn_since;  /* below battery_warn since then, 0 not below */
    int64_t battery_low_since;   /* below battery_surface since then, 0 not below */
    bool battery_warned;         /* the warning was given (again once above warn) */
    char note[200];              /* an event that is no transition (the battery warning) */
    int transitions;
} auv_arming;

/* What an update did (bits). */
enum { AUV_ARMING_CHANGED = 1, AUV_ARMING_NOTE = 2 };

/* Disarmed ("starting: no reading of the inputs yet") at now. */
void auv_arming_init(auv_arming *a, const auv_safety_config *cfg, int64_t now);
/* The inputs as read at now (known false: not read, stale): the transitions they make. */
int auv_arming_update(auv_arming *a, const auv_safety_inputs *in, int64_t now);
/* The operator's abort (authenticated): ABORTED from countdown or running. */
int auv_arming_abort(auv_arming *a, const char *reason, int64_t now);
/* The mission ended by itself (the behavior's mission_end, status 0 complete): ENDED
 * from running; an aborted mission that ended stays aborted. */
int auv_arming_mission_ended(auv_arming *a, int status, const char *why, int64_t now);
/* The thrusters may be driven (running), or driven to surface (aborted). */
bool auv_arming_may_drive(int state);

#ifdef __cplusplus
}
#endif
#endif
