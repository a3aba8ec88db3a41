/* libFuzzer: the LCM message handlers of the processes themselves.
 *
 * Every process that subscribes to a channel is linked into this program
 * (its main() renamed auv_main_<name> by the Makefile) and started as it would
 * be on the vehicle, with the vehicle's configuration (devices pointed
 * nowhere), each in its own thread and on its own in-process LCM (memq://).
 * lib/proc's driver hook stops each one where its loop would begin; from then
 * on each input is one message: the first byte picks a process and one of the
 * channels it subscribes to, the rest is published there, and that process
 * runs a few passes of its own loop (lcm_handle through the generated decoder
 * with its wire-format check, the handler, and whatever timers are due). The
 * processes run one at a time, so their shared state (the log, the clock) is
 * never touched by two threads at once.
 *
 * The second byte's low bit puts the channel's type fingerprint in front of
 * the rest, so that most inputs get past the decoder's first check; the seed
 * corpus holds real messages taken from a simulated mission's log.
 *
 * A process that ends (the behavior, when its mission is over) is started
 * again. The processes' logs go to /dev/null, their stderr too (libFuzzer's
 * -close_fd_mask=2 is added; its own reports and the sanitizers' still show).
 */
#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <lcm/lcm.h>

#include "log/log.h"
#include "proc/proc.h"

#include <auv_altitude_t.h>
#include <auv_arming_t.h>
#include <auv_behavior_event_t.h>
#include <auv_camera_cmd_t.h>
#include <auv_command_t.h>
#include <auv_dac_in_t.h>
#include <auv_depth_t.h>
#include <auv_dropper_t.h>
#include <auv_frame_event_t.h>
#include <auv_heartbeat_t.h>
#include <auv_ping_t.h>
#include <auv_sim_fault_t.h>
#include <auv_thrust_t.h>
#include <auv_tick_t.h>
#include <auv_vehicle_state_t.h>
#include <auv_waypoint_t.h>

int LLVMFuzzerRunDriver(int *argc, char ***argv, int (*cb)(const uint8_t *data, size_t size));

typedef int (*main_fn)(int argc, char **argv);
#define PROCS(X) X(acoustics) X(behavior) X(camera) X(dac) X(depth) X(dvl) X(propulsion) X(sim) X(arming)
#define DECLARE(n) int auv_main_##n(int argc, char **argv);
PROCS(DECLARE)

#define ENUMERATE(n) P_##n,
enum { PROCS(ENUMERATE) P_COUNT };

typedef struct {
    const char *name;
    main_fn main;
    const char *extra[4]; /* options after the common ones */
    pthread_t thread;
    auv_proc *proc;       /* while it waits in the driver */
    bool ended;           /* main returned: start again */
    /* The input handed over, and the handshake. */
    const char *channel;
    const uint8_t *msg;
    size_t len;
    bool pending;
} hosted;

#define HOSTED(n) [P_##n] = {.name = #n, .main = auv_main_##n},
static hosted g_procs[P_COUNT];

/* Every channel a hosted process subscribes to, with its type's fingerprint.
 * The order is the corpus's: append, never reorder. */
typedef struct {
    int proc;
    const char *channel;
    int64_t (*hash)(void);
} entry;

static const entry g_entries[] = {
    {P_acoustics, "STATE", __auv_vehicle_state_t_get_hash},
    {P_behavior, "TICK", __auv_tick_t_get_hash},
    {P_behavior, "STATE", __auv_vehicle_state_t_get_hash},
    {P_behavior, "FRAME_FRONT", __auv_frame_event_t_get_hash},
    {P_behavior, "FRAME_DOWN", __auv_frame_event_t_get_hash},
    {P_behavior, "PING", __auv_ping_t_get_hash},
    {P_camera, "CAMERA_CMD", __auv_camera_cmd_t_get_hash},
    {P_camera, "STATE", __auv_vehicle_state_t_get_hash},
    {P_camera, "SIM_FRAME_FRONT", __auv_frame_event_t_get_hash},
    {P_dac, "THRUST", __auv_thrust_t_get_hash},
    {P_dac, "DROPPER", __auv_dropper_t_get_hash},
    {P_depth, "DAC_IN", __auv_dac_in_t_get_hash},
    {P_dvl, "DEPTH", __auv_depth_t_get_hash},
    {P_dvl, "ALTIMETER", __auv_altitude_t_get_hash},
    {P_dvl, "TICK", __auv_tick_t_get_hash},
    {P_propulsion, "STATE", __auv_vehicle_state_t_get_hash},
    {P_propulsion, "WAYPOINT", __auv_waypoint_t_get_hash},
    {P_propulsion, "HEARTBEAT", __auv_heartbeat_t_get_hash},
    {P_propulsion, "DAC_IN", __auv_dac_in_t_get_hash},
    {P_sim, "CAMERA_CMD", __auv_camera_cmd_t_get_hash},
    {P_sim, "SIM_FAULT", __auv_sim_fault_t_get_hash},
    {P_behavior, "COMMAND", __auv_command_t_get_hash},
    {P_camera, "COMMAND", __auv_command_t_get_hash},
    {P_arming, "DAC_IN", __auv_dac_in_t_get_hash},
    {P_arming, "COMMAND", __auv_command_t_get_hash},
    {P_arming, "BEHAVIOR_EVENT", __auv_behavior_event_t_get_hash},
    {P_propulsion, "ARMING", __auv_arming_t_get_hash},
    {P_behavior, "ARMING", __auv_arming_t_get_hash},
    {P_behavior, "DROPPER_STATUS", __auv_dropper_t_get_hash},
    {P_behavior, "HEARTBEAT", __auv_heartbeat_t_get_hash},
};
#define N_ENTRIES (sizeof g_entries / sizeof g_entries[0])

static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t g_cond = PTHREAD_COND_INITIALIZER;
static __thread hosted *t_self;
static char g_run_dir[PATH_MAX], g_conf[PATH_MAX + 32], g_mission[PATH_MAX + 32];

/* Passes of a process's loop per input: the message, what its handler
 * published to itself, and a due timer or two. */
#define PASSES 4

static int drive(auv_proc *p)
{
    hosted *h = t_self;
    pthread_mutex_lock(&g_lock);
    h->proc = p;
    pthread_cond_broadcast(&g_cond);
    for (;;) {
        while (!h->pending)
            pthread_cond_wait(&g_cond, &g_lock);
        lcm_publish(auv_proc_lcm(p), h->channel, h->msg, (unsigned)h->len);
        int ended = 0;
        for (int i = 0; i < PASSES && !ended; i++)
            ended = auv_proc_step(p, 0);
        /* What its timers published to itself (memq keeps every message for
         * the instance that sent it until handled): drained, or it piles up. */
        for (int i = 0; i < 10000 && !ended && lcm_handle_timeout(auv_proc_lcm(p), 0) > 0; i++) {
        }
        h->pending = false;
        pthread_cond_broadcast(&g_cond);
        if (ended) {
            h->proc = NULL;
            h->ended = true; /* at once: main has yet to return */
            pthread_mutex_unlock(&g_lock);
            return 0;
        }
    }
}

static void *host_thread(void *arg)
{
    hosted *h = arg;
    t_self = h;
    char name[64];
    snprintf(name, sizeof name, "%s", h->name);
    char *argv[16] = {name, "--config", g_conf, "--lcm-url", "memq://"};
    int argc = 5;
    for (int i = 0; i < 4 && h->extra[i]; i++)
        argv[argc++] = (char *)h->extra[i];
    argv[argc] = NULL;
    int rc = h->main(argc, argv);
    pthread_mutex_lock(&g_lock);
    if (!h->ended && !h->proc && rc != 0)
        fprintf(stderr, "fuzz_lcm_handlers: auv-%s exited with %d\n", h->name, rc);
    h->ended = true;
    h->proc = NULL;
    pthread_cond_broadcast(&g_cond);
    pthread_mutex_unlock(&g_lock);
    return NULL;
}

/* Starts h and waits until it is in its loop; 0, or -1 when it exited first. */
static int start(hosted *h)
{
    pthread_attr_t attr;
    pthread_attr_init(&attr);
    pthread_attr_setstacksize(&attr, 16u << 20);
    pthread_mutex_lock(&g_lock);
    h->ended = false;
    h->proc = NULL;
    if (pthread_create(&h->thread, &attr, host_thread, h) != 0) {
        pthread_mutex_unlock(&g_lock);
        return -1;
    }
    pthread_attr_destroy(&attr);
    while (!h->proc && !h->ended)
        pthread_cond_wait(&g_cond, &g_lock);
    int ok = h->proc ? 0 : -1;
    pthread_mutex_unlock(&g_lock);
    if (ok != 0) {
        pthread_join(h->thread, NULL);
        return -1;
    }
    return 0;
}

static int one_input(const uint8_t *data, size_t size)
{
    if (size < 2)
        return 0;
    const entry *e = &g_entries[data[0] % N_ENTRIES];
    hosted *h = &g_procs[e->proc];
    static uint8_t buf[1 << 20];
    size_t len = 0;
    if (data[1] & 1) {
        uint64_t hash = (uint64_t)e->hash();
        for (int i = 0; i < 8; i++)
            buf[len++] = (uint8_t)(hash >> (56 - 8 * i));
    }
    size_t rest = size - 2 < sizeof buf - len ? size - 2 : sizeof buf - len;
    memcpy(buf + len, data + 2, rest);
    len += rest;

    pthread_mutex_lock(&g_lock);
    bool ended = h->ended;
    pthread_mutex_unlock(&g_lock);
    if (ended) {
        pthread_join(h->thread, NULL);
        if (start(h) != 0) {
            fprintf(stderr, "fuzz_lcm_handlers: auv-%s does not start again\n", h->name);
            abort();
        }
    }
    pthread_mutex_lock(&g_lock);
    h->channel = e->channel;
    h->msg = buf;
    h->len = len;
    h->pending = true;
    pthread_cond_broadcast(&g_cond);
    while (h->pending)
        pthread_cond_wait(&g_cond, &g_lock);
    pthread_mutex_unlock(&g_lock);
    return 0;
}

/* The run directory, with every log a link to /dev/null. */
static int make_run_dir(void)
{
    snprintf(g_run_dir, sizeof g_run_dir, "%s/auv-fuzz-XXXXXX", getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp");
    if (!mkdtemp(g_run_dir))
        return -1;
    static const char *const logs[] = {"errors.log", "events.log", "state.log", "front.log", NULL};
    char path[PATH_MAX + 64];
    for (int i = 0; logs[i]; i++) {
        snprintf(path, sizeof path, "%s/%s", g_run_dir, logs[i]);
        if (symlink("/dev/null", path) != 0)
            return -1;
    }
    for (int i = 0; i < P_COUNT; i++) {
        snprintf(path, sizeof path, "%s/%s.log", g_run_dir, g_procs[i].name);
        if (symlink("/dev/null", path) != 0)
            return -1;
    }
    setenv("AUV_RUN_DIR", g_run_dir, 1);
    setenv("AUV_JOURNAL", "0", 1); /* a journal of millions of inputs would only fill the disk */
    return 0;
}

/* The vehicle's configuration with the devices pointed nowhere: a closed local
 * port for the DAC module, paths that do not exist for the serial lines, the
 * cameras on the simulator's channels (the simulator puts its own devices in
 * the run directory and its Modbus server on a free port). */
static int write_config(const char *root)
{
    snprintf(g_conf, sizeof g_conf, "%s/fuzz.conf", g_run_dir);
    FILE *f = fopen(g_conf, "w");
    if (!f)
        return -1;
    fprintf(f, "include \"%s/config/sim.conf\";\n", root);
    fprintf(f, "dac { device = \"tcp://127.0.0.1:9\"; }\n");
    static const char *const lines[] = {"dvl", "altimeter", "acoustics"};
    for (int i = 0; i < 3; i++)
        fprintf(f, "%s { device = \"%s/no-%s\"; }\n", lines[i], g_run_dir, lines[i]);
    fclose(f);
    snprintf(g_mission, sizeof g_mission, "%s/script/missions/demo.auv", root);
    return 0;
}

int main(int argc, char **argv)
{
    hosted procs[P_COUNT] = {PROCS(HOSTED)};
    memcpy(g_procs, procs, sizeof procs);
    /* The tree's root: two levels above build/fuzz/<this program>. */
    char root[PATH_MAX];
    const char *env_root = getenv("AUV_ROOT");
    if (env_root) {
        snprintf(root, sizeof root, "%s", env_root);
    } else {
        char self[PATH_MAX];
        ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
        if (n <= 0)
            return 1;
        self[n] = 0;
        for (int up = 0; up < 3; up++) {
            char *slash = strrchr(self, '/');
            if (slash)
                *slash = 0;
        }
        snprintf(root, sizeof root, "%s", self);
    }
    if (make_run_dir() || write_config(root)) {
        fprintf(stderr, "fuzz_lcm_handlers: cannot set up a run directory: %s\n", strerror(errno));
        return 1;
    }
    g_procs[P_behavior].extra[0] = "--mission";
    g_procs[P_behavior].extra[1] = g_mission;
    g_procs[P_behavior].extra[2] = "--budget";
    g_procs[P_behavior].extra[3] = "1000000";
    g_procs[P_camera].extra[0] = "--name";
    g_procs[P_camera].extra[1] = "front";

    auv_proc_set_driver(drive);
    for (int i = 0; i < P_COUNT; i++)
        if (start(&g_procs[i]) != 0) {
            fprintf(stderr, "fuzz_lcm_handlers: auv-%s did not start (configuration %s)\n", g_procs[i].name,
                    g_conf);
            return 1;
        }
    /* Errors are published on LCM as well; here they would pile up unread. */
    auv_log_set_lcm(NULL);
    /* lib/proc caught SIGINT and SIGTERM for the processes; libFuzzer keeps a handler it
     * finds, so without this it would not stop on SIGINT (script/fuzz-run's budget). */
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);

    /* Unless told otherwise: the processes' stderr closed, and no leak search
     * after every input (a process keeps state from one message to the next,
     * so allocations outnumber frees and libFuzzer would search after each
     * one, at 30 times the cost of the input; leaks are the business of
     * make test SAN=1 and the valgrind run, and of LeakSanitizer at exit). */
    char **args = calloc((size_t)argc + 3, sizeof *args);
    int n = 0;
    bool has_mask = false, has_leaks = false;
    for (int i = 0; i < argc; i++) {
        args[n++] = argv[i];
        has_mask |= !strncmp(argv[i], "-close_fd_mask=", 15);
        has_leaks |= !strncmp(argv[i], "-detect_leaks=", 14);
    }
    if (!has_mask)
        args[n++] = "-close_fd_mask=2";
    if (!has_leaks)
        args[n++] = "-detect_leaks=0";
    args[n] = NULL;
    return LLVMFuzzerRunDriver(&n, &args, one_input);
}
