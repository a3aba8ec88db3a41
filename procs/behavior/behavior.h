/* The behavior process's parts: the mission (queue, events, dispatch), the
 * vehicle built-ins scripts call, and the compiled behaviors. */
#ifndef AUV_BEHAVIOR_H
#define AUV_BEHAVIOR_H

#include "command/command.h"
#include "proc/proc.h"
#include "script/script.h"

#include <auv_arming_t.h>
#include <auv_dropper_t.h>
#include <auv_frame_event_t.h>
#include <auv_heartbeat_t.h>
#include <auv_ping_t.h>
#include <auv_tick_t.h>
#include <auv_vehicle_state_t.h>
#include <auv_waypoint_t.h>
#include <stdbool.h>

#define MAX_QUEUE 256
/* The mission's exit status when the operator aborted it (COMMAND "abort"). */
#define MISSION_ABORTED 3
/* ... when the kill switch ended it (ARMING killed, safety.restart_on_rearm off). */
#define MISSION_KILLED 4
#define MAX_PENDING 64
#define MAX_DEVICES 32
/* A device whose last heartbeat is older than this (event time) reads as "silent". */
#define HEALTH_SILENT_US 3000000

/* A frame or ping received since the last tick, waiting for a tick to name it. */
typedef struct {
    char channel[16];
    int32_t sequence;
    int64_t utime;
    void *msg; /* a copy of the message: auv_frame_event_t*, auv_ping_t*, auv_command_t*, auv_arming_t*,
                * auv_dropper_t* or auv_heartbeat_t*, by channel */
    bool named; /* a published tick lists it */
} pending_input;

/* A recorded tick waits for the inputs it names at most this many ticks (6.4 s of mission):
 * frames come from a logger of their own and may be merged into the log after later ticks. */
#define MAX_HELD_TICKS 64

typedef struct mission {
    auv_proc *proc;
    auv_vm *vm;
    const char *mission_path;
    bool replay;
    lcm_t *out;            /* where decisions go: the bus, or in replay a log file */

    /* the vehicle as the current event sees it */
    auv_vehicle_state_t state;   /* latest STATE heard (what the next tick will carry) */
    auv_vehicle_state_t robot;   /* the state of the tick being handled */
    int64_t event_utime;         /* now() inside a handler */

    /* the behaviors */
    auv_handle *queue[MAX_QUEUE];
    int queue_head, queue_len;
    auv_handle *active;
    char active_name[160];
    bool leave_requested;
    char leave_reason[256];
    bool front_on, down_on;      /* cameras the active behavior started */
    int front_mode, down_mode;   /* their modes, restated once a second */
    auv_waypoint_t last_request; /* the propulsion request in force, restated once a second */
    bool have_request;
    bool started;                /* main() has run */
    bool finished;
    int status;
    int64_t start_utime;
    double time_limit_s;         /* 0: none */

    /* the operator's commands (COMMAND, authenticated by lib/command) */
    auv_command_verifier *commands;
    bool wait_for_start;         /* behavior.wait_for_start: main() runs on a "start" command */
    bool start_commanded;
    bool aborting;               /* "abort": surfacing, the mission ends at the surface */
    char abort_why[200];         /* "aborted by the operator", "leak", ... */
    int64_t abort_utime;
    double abort_surface_depth, abort_timeout_s;

    /* the vehicle's status, as the ticks name it (readable by behaviors) */
    bool arming_required;        /* devices.arming: the mission runs while ARMING says running */
    bool restart_on_rearm;       /* safety.restart_on_rearm */
    int arming_state;            /* the last ARMING's state, -1 none heard */
    char arming_reason[200];
    int64_t arming_kept_since;   /* the last ARMING kept as an input: its since (a change keeps a new one) */
    int arming_kept_state;
    bool have_dropper;           /* a DROPPER_STATUS came */
    int32_t markers_left;
    char last_drop[200];         /* "" none yet, "accepted", "refused: why" */
    struct {
        char name[32];
        int8_t state;            /* heartbeat_t STATE_ */
        char status[64];
        int64_t utime;
    } health[MAX_DEVICES];
    int n_health;
    auv_vm_options vm_options;   /* to start the mission again from the start (restart_on_rearm) */

    /* inputs */
    pending_input pending[MAX_PENDING];
    int n_pending;
    int32_t tick_seq;
    int64_t tick_utime[16];      /* of the last TICKs published, by sequence % 16 (live: only they are run) */
    int64_t *foreign_ticks;
    int32_t out_seq;
    int32_t event_seq;
    auv_tick_t *held[MAX_HELD_TICKS]; /* replay: ticks, in order, the first waiting for an input it names */
    int n_held;
    int64_t *errors, *ticks, *dropped_inputs, *publish_failures;
    int64_t *vm_bytes;           /* the script heap, in the heartbeat (make bench-load watches it) */

    /* native types */
    auv_native_type *robot_type, *image_type, *ping_type, *bin_type, *compiled_type;
} mission;

/* events.c: what the mission and the built-ins both use */
void events_emit(mission *m, const char *kind, const char *behavior, const char *text, int status);
/* Seconds since main() ran, by the events' clock; computed in double, since a
 * time from a message may be anything. */
double events_elapsed_s(const mission *m);

/* mission.c */
int mission_load(mission *m);
void mission_on_tick(mission *m, const auv_tick_t *tick);
void mission_end(mission *m, int status, const char *why);
/* The status inputs (ARMING, DROPPER_STATUS, HEARTBEAT): what behaviors read. */
void mission_on_status(mission *m, const char *channel, const void *msg);
/* Frees a pending input's message by its channel's type. */
void mission_free_input(const char *channel, void *msg);
/* Frees the pending input p and closes the gap, keeping the others in their order of
 * arrival: a tick names the unnamed inputs in that order, and two ARMING changes kept
 * between ticks (countdown, then running, at one instant) must run in it. */
void mission_drop_input(mission *m, pending_input *p);

/* vehicle_builtins.c: registers now(), leave(), setWaypoint(), cameras, drop(), ... and the native types */
int vehicle_register(mission *m);
auv_value vehicle_robot(mission *m);
auv_value vehicle_image(mission *m, const auv_frame_event_t *frame);
auv_value vehicle_ping(mission *m, const auv_ping_t *ping);
void vehicle_stop_cameras(mission *m);
/* The frame behind an image value (NULL if it is not one). */
const auv_frame_event_t *vehicle_frame_of(mission *m, auv_value image);
void vehicle_idle(mission *m);
void vehicle_surface(mission *m);
/* Restates the propulsion request and the cameras' modes, so that a process that
 * started late, or was restarted, takes up what is in force. */
void vehicle_restate(mission *m);
/* Where script print() goes: stdout, the process log and a "print" event. */
auv_print_fn vehicle_print_fn(void);

/* The commands behind the built-ins, for compiled behaviors to call too. */
void vehicle_set_waypoint(mission *m, const double pos[3], double heading);
void vehicle_hold_depth(mission *m, double depth, double heading);
void vehicle_camera(mission *m, const char *camera, int mode);
void vehicle_drop(mission *m);
void vehicle_leave(mission *m, const char *reason);

/* native_behaviors.c: behaviors written in C, queued from scripts like any other */
int native_behaviors_register(mission *m);

#endif
