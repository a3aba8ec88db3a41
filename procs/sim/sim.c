#include "sim.h"

#include <math.h>
#include <poll.h>
#include <string.h>

#include <auv_camera_cmd_t.h>
#include "clock/clock.h"
#include "log/log.h"
#include "truth.h"

static void add_device(sim_ctx *s, const char *section, const char *key, const char *value, const char *link)
{
    if (s->n_devices >= sizeof s->devices / sizeof s->devices[0]) return;
    s->devices[s->n_devices++] = (sim_device_entry){section, key, value, link};
}

static void on_camera_cmd(const lcm_recv_buf_t *rbuf, const char *channel, const auv_camera_cmd_t *msg, void *user)
{
    (void)rbuf, (void)channel;
    sim_ctx *s = user;
    sim_cameras_command(s->cameras, msg->camera, msg->mode, msg->rate);
}

/* A fault changed a device: what the simulator around it must do. */
static void on_fault_changed(void *user, int what)
{
    sim_ctx *s = user;
    char err[512];
    switch (what) {
    case SIM_FAULT_DAC_STOPPED: sim_apply_outputs(s); break;
    case SIM_FAULT_DAC_BACK: sim_watch_dac(s); break;
    case SIM_FAULT_LINE_BACK:
        sim_watch_dvl(s);
        /* The stable link now points at the new pseudo-terminal. */
        if (sim_devices_write(auv_log_run_dir(), s->devices, s->n_devices, err, sizeof err))
            auv_error("sim-devices.conf", "%s", err);
        break;
    default: break;
    }
}

static void on_fault(const lcm_recv_buf_t *rbuf, const char *channel, const auv_sim_fault_t *f, void *user)
{
    (void)rbuf, (void)channel;
    sim_ctx *s = user;
    /* The world up to now first, so the fault falls between the records already due. */
    sim_advance(s, auv_clock_now());
    sim_faults_inject(&s->faults, f, s->world.time);
}

int sim_setup(sim_ctx *s, auv_proc *p)
{
    char err[512];
    const auv_config *cfg = auv_proc_config(p);
    s->proc = p;
    auv_config_reader set;
    auv_config_reader_init(&set, cfg);
    s->seed = (uint32_t)auv_config_read_real_in(&set, "sim.seed", 1, 0, 4294967295.0);
    s->truth_period = 1.0 / auv_config_read_real_in(&set, "sim.truth_rate", 50, 0.1, 1000);
    s->max_lag = auv_config_read_real_in(&set, "sim.max_lag", 30.0, 0.01, 3600);
    if (auv_config_reader_status(&set, err, sizeof err)) {
        auv_error("config", "%s", err);
        return -1;
    }
    if (sim_world_load(&s->world, cfg, s->seed, err, sizeof err)) {
        auv_error("config", "%s", err);
        return -1;
    }
    if (sim_dvl_init(&s->dvl, cfg, s->seed, err, sizeof err) ||
        sim_altimeter_init(&s->altimeter, cfg, s->seed, err, sizeof err) ||
        sim_acoustics_init(&s->acoustics, cfg, &s->world.pool, s->seed, err, sizeof err) ||
        sim_dac_init(&s->dac, cfg, s->seed, sim_devices_previous_port(auv_log_run_dir()), err, sizeof err)) {
        auv_error("sim", "%s", err);
        return -1;
    }
    s->cameras = sim_cameras_new(&s->world.pool, cfg, s->seed, auv_proc_frames_lcm(p), err, sizeof err);
    if (!s->cameras) {
        auv_error("config", "%s", err);
        return -1;
    }
    s->camera_cmd_sub = auv_camera_cmd_t_subscribe(auv_proc_lcm(p), "CAMERA_CMD", on_camera_cmd, s);
    add_device(s, "acoustics", "device", s->acoustics.pty.path, "acoustics");
    add_device(s, "altimeter", "device", s->altimeter.pty.path, "altimeter");
    add_device(s, "dac", "device", s->dac.address, NULL);
    add_device(s, "dvl", "device", s->dvl.pty.path, "dvl");
    s->steps = auv_proc_counter(p, "steps");
    s->skipped_us = auv_proc_counter(p, "skipped_us");
    s->dvl_ensembles = auv_proc_counter(p, "dvl_ensembles");
    s->altimeter_lines = auv_proc_counter(p, "altimeter_lines");
    s->pings = auv_proc_counter(p, "pings");
    s->modbus_requests = auv_proc_counter(p, "modbus_requests");
    s->markers_dropped = auv_proc_counter(p, "markers_dropped");
    s->frames = auv_proc_counter(p, "frames");
    s->frames_skipped = auv_proc_counter(p, "frames_skipped");
    s->start_utime = auv_clock_now();
    s->faults = (sim_faults){.proc = p, .dac = &s->dac, .dvl = &s->dvl,
                             .lines = {&s->dvl.pty, &s->altimeter.pty, &s->acoustics.pty},
                             .changed = on_fault_changed, .user = s};
    sim_faults_init(&s->faults, s->seed);
    s->fault_sub = auv_sim_fault_t_subscribe(auv_proc_lcm(p), "SIM_FAULT", on_fault, s);
    /* The DAC module's inputs hold a reading before the first client can ask (a
     * client that connects within the first step would otherwise read zeros). */
    sim_dac_sample(&s->dac, &s->world);
    if (sim_devices_write(auv_log_run_dir(), s->devices, s->n_devices, err, sizeof err)) {
        auv_error("sim-devices.conf", "%s", err);
        return -1;
    }
    for (size_t i = 0; i < s->n_devices; i++)
        auv_info("%s.%s = \"%s\"", s->devices[i].section, s->devices[i].key, s->devices[i].value);
    return 0;
}

void sim_teardown(sim_ctx *s)
{
    sim_devices_remove(auv_log_run_dir(), s->devices, s->n_devices);
    if (s->camera_cmd_sub) auv_camera_cmd_t_unsubscribe(auv_proc_lcm(s->proc), s->camera_cmd_sub);
    s->camera_cmd_sub = NULL;
    if (s->fault_sub) auv_sim_fault_t_unsubscribe(auv_proc_lcm(s->proc), s->fault_sub);
    s->fault_sub = NULL;
    sim_faults_free(&s->faults);
    sim_dvl_free(&s->dvl);
    sim_altimeter_free(&s->altimeter);
    sim_acoustics_free(&s->acoustics);
    sim_dac_free(&s->dac);
    sim_cameras_free(s->cameras);
    sim_world_free(&s->world);
    s->cameras = NULL;
}

static void on_dvl_input(auv_proc *p, int fd, short revents, void *user)
{
    (void)p, (void)fd, (void)revents;
    sim_dvl_on_input(user);
}

static void on_dac_client(auv_proc *p, int fd, short revents, void *user)
{
    (void)revents;
    sim_ctx *s = user;
    /* Bring the world up to the instant the request arrived first, so the outputs change
     * then: after a stall of the simulator (a loaded machine), catching up to now with the
     * old outputs would drive the thrusters on for the whole stall after the DAC process
     * had zeroed them (tens of milliseconds of wall time, five to twenty times that of the
     * vehicle's at warp). The timer takes the world on from there. */
    int64_t now = auv_clock_now(), arrived_wall = sim_dac_arrival_wall_us(fd);
    int64_t arrived = arrived_wall > 0 ? auv_clock_at_wall(arrived_wall) : now;
    sim_advance(s, arrived < now ? arrived : now);
    int rc = sim_dac_serve(&s->dac, fd);
    if (rc < 0) auv_proc_unwatch_fd(p, fd);
    if (rc > 0) sim_apply_outputs(s);
}

void sim_tick(sim_ctx *s)
{
    /* Requests that came while the simulator was busy are served before the world is
     * taken to now, each at its arrival (on_dac_client): the loop runs its timers
     * before it polls the sockets. */
    for (int i = 0; i < SIM_DAC_MAX_CLIENTS; i++) {
        int fd = s->dac.clients[i];
        struct pollfd pfd = {fd, POLLIN, 0};
        if (fd >= 0 && poll(&pfd, 1, 0) == 1 && (pfd.revents & POLLIN)) on_dac_client(s->proc, fd, pfd.revents, s);
    }
    sim_advance(s, auv_clock_now());
}

static void on_dac_listen(auv_proc *p, int fd, short revents, void *user)
{
    (void)fd, (void)revents;
    sim_ctx *s = user;
    int client = sim_dac_accept(&s->dac);
    if (client >= 0 && auv_proc_watch_fd(p, client, POLLIN, on_dac_client, s)) {
        auv_warn(s->dac.address, "no room to watch another Modbus client");
        sim_dac_drop(&s->dac, client);
    }
}

void sim_watch_dvl(sim_ctx *s)
{
    if (s->dvl.pty.master >= 0) auv_proc_watch_fd(s->proc, s->dvl.pty.master, POLLIN, on_dvl_input, &s->dvl);
}

void sim_watch_dac(sim_ctx *s)
{
    if (s->dac.listen_fd >= 0) auv_proc_watch_fd(s->proc, s->dac.listen_fd, POLLIN, on_dac_listen, s);
}

static int64_t world_utime(const sim_ctx *s) { return s->start_utime + (int64_t)llround(s->world.time * 1e6); }

void sim_apply_outputs(sim_ctx *s)
{
    double volts[AUV_DAC_MAX_OUTPUTS];
    sim_dac_outputs(&s->dac, volts);
    sim_world_set_outputs(&s->world, volts, (size_t)s->dac.layout.n_outputs);
    if (s->dac.returned) {
        /* What a client does first after the module came back: the fault tests read it here. */
        s->dac.returned = false;
        char text[256];
        size_t len = 0;
        for (int i = 0; i < s->dac.layout.n_outputs && len < sizeof text - 16; i++)
            len += (size_t)snprintf(text + len, sizeof text - len, "%s%.3f", i ? " " : "", volts[i]);
        auv_log_event("dac: first write after the module returned: outputs [%s] V", text);
    }
    if (sim_dac_dropper_pulsed(&s->dac)) {
        if (sim_world_drop(&s->world))
            auv_log_event("marker %zu dropped at [%.3f, %.3f, %.3f]", s->world.n_markers, s->world.body.position[0],
                          s->world.body.position[1], s->world.body.position[2]);
        else
            auv_info("dropper pulsed with no marker left");
    }
}

/* One step of the world and whatever falls due in it. */
static void step(sim_ctx *s)
{
    sim_world_step(&s->world);
    (*s->steps)++;
    int64_t utime = world_utime(s);
    sim_dvl_update(&s->dvl, &s->world, utime);
    sim_altimeter_update(&s->altimeter, &s->world);
    sim_acoustics_update(&s->acoustics, &s->world);
    sim_dac_sample(&s->dac, &s->world);
    sim_cameras_update(s->cameras, &s->world, utime);
    if (s->world.time + 1e-9 >= s->next_truth) {
        s->next_truth += s->truth_period;
        if (s->next_truth < s->world.time) s->next_truth = s->world.time + s->truth_period;
        sim_truth_publish(auv_proc_lcm(s->proc), &s->world, utime);
    }
}

void sim_advance(sim_ctx *s, int64_t until_utime)
{
    double target = (double)(until_utime - s->start_utime) * 1e-6;
    double h = s->world.dynamics.step;
    if (target - s->world.time > s->max_lag) {
        /* The machine stalled (or the process was stopped): jump rather than race
         * through the backlog, and say so; the world's time stays the clock's. */
        double skip = target - s->world.time - h;
        *s->skipped_us += (int64_t)(skip * 1e6);
        auv_warn("sim", "fell %.3f s of simulated time behind the clock: skipped", skip);
        s->start_utime += (int64_t)(skip * 1e6);
    }
    while (s->world.time + h <= (double)(until_utime - s->start_utime) * 1e-6 + 1e-9) step(s);
    sim_faults_update(&s->faults, s->world.time);
    /* The heartbeat's counters */
    *s->dvl_ensembles = (int64_t)s->dvl.sent;
    *s->altimeter_lines = (int64_t)s->altimeter.sent;
    *s->pings = (int64_t)s->acoustics.sent;
    *s->modbus_requests = (int64_t)s->dac.requests;
    *s->markers_dropped = (int64_t)s->world.n_markers;
    *s->frames = (int64_t)sim_cameras_published(s->cameras);
    *s->frames_skipped = (int64_t)sim_cameras_skipped(s->cameras);
}

double sim_free_run(sim_ctx *s, double seconds)
{
    /* Give a reader a second to open the DVL's line and start it, as the dvl process
     * would; start it anyway after that, so the run always produces its output. */
    for (int i = 0; i < 100 && !s->dvl.pinging; i++) {
        struct pollfd pfd = {.fd = s->dvl.pty.master, .events = POLLIN};
        if (poll(&pfd, 1, 10) > 0) sim_dvl_on_input(&s->dvl);
    }
    s->dvl.pinging = true;
    int64_t t0 = auv_clock_mono_us();
    double end = s->world.time + seconds;
    while (s->world.time < end) {
        step(s);
        sim_dvl_on_input(&s->dvl);
    }
    return (double)(auv_clock_mono_us() - t0) * 1e-6;
}
