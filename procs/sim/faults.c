#include "faults.h"

#include <string.h>

#include "log/log.h"

static const char *const line_names[SIM_FAULT_LINES] = {"dvl", "altimeter", "acoustics"};

static int line_index(const char *device)
{
    for (int i = 0; i < SIM_FAULT_LINES; i++)
        if (!strcmp(device, line_names[i])) return i;
    return -1;
}

static void dac_down(sim_faults *f, double now, double duration)
{
    for (int i = 0; i < SIM_DAC_MAX_CLIENTS; i++)
        if (f->dac->clients[i] >= 0) auv_proc_unwatch_fd(f->proc, f->dac->clients[i]);
    if (f->dac->listen_fd >= 0) auv_proc_unwatch_fd(f->proc, f->dac->listen_fd);
    sim_dac_stop(f->dac);
    f->changed(f->user, SIM_FAULT_DAC_STOPPED);
    f->dac_back_at = now + duration;
}

static void close_line(sim_faults *f, int i, double now, double duration)
{
    sim_pty *d = f->lines[i];
    if (d->master < 0) return; /* closed already: the first reopening time stands */
    if (i == 0) auv_proc_unwatch_fd(f->proc, d->master); /* only the DVL's line is watched */
    sim_pty_close(d);
    f->reopen_at[i] = now + duration;
}

static void reopen_line(sim_faults *f, int i, double now)
{
    char err[256];
    sim_pty *d = f->lines[i];
    if (sim_pty_reopen(d, err, sizeof err)) {
        auv_warn("fault", "%s; trying again", err);
        f->reopen_at[i] = now + 0.1;
        return;
    }
    f->reopen_at[i] = -1;
    f->changed(f->user, SIM_FAULT_LINE_BACK);
    auv_log_event("fault over: %s line reopened (now %s)", line_names[i], d->path);
}

void sim_faults_inject(sim_faults *faults, const auv_sim_fault_t *f, double now)
{
    double duration = f->duration > 0 ? f->duration : 0;
    int i = line_index(f->device);
    if (!strcmp(f->fault, "dac_down")) {
        if (faults->dac->down) return;
        dac_down(faults, now, duration);
    } else if (!strcmp(f->fault, "no_lock")) {
        faults->dvl->no_lock_until = now + duration;
    } else if (i < 0) {
        auv_warn("fault", "%s: no such serial line (dvl, altimeter or acoustics): \"%s\" ignored", f->device, f->fault);
        return;
    } else if (!strcmp(f->fault, "garbage")) {
        uint8_t buf[4096];
        size_t n = f->bytes > 0 ? (size_t)f->bytes : 0;
        if (n > sizeof buf) n = sizeof buf;
        for (size_t k = 0; k < n; k++) buf[k] = (uint8_t)(sim_noise_uniform(faults->noise) * 256);
        sim_pty_write(faults->lines[i], buf, n);
    } else if (!strcmp(f->fault, "truncate")) {
        faults->lines[i]->truncate_next = true;
    } else if (!strcmp(f->fault, "close")) {
        close_line(faults, i, now, duration);
    } else {
        auv_warn("fault", "unknown fault \"%s\" ignored", f->fault);
        return;
    }
    (*faults->injected)++;
    auv_log_event("fault: %s %s (%.3f s, %d bytes)", f->fault, f->device, duration, (int)f->bytes);
}

void sim_faults_init(sim_faults *f, uint32_t seed)
{
    f->dac_back_at = -1;
    for (int i = 0; i < SIM_FAULT_LINES; i++) f->reopen_at[i] = -1;
    f->noise = sim_noise_new(seed, "faults");
    f->injected = auv_proc_counter(f->proc, "faults");
}

void sim_faults_free(sim_faults *f)
{
    sim_noise_free(f->noise);
    f->noise = NULL;
}

void sim_faults_update(sim_faults *f, double now)
{
    if (f->dac_back_at >= 0 && now >= f->dac_back_at) {
        char err[256];
        if (sim_dac_restart(f->dac, err, sizeof err)) {
            auv_warn("fault", "%s; trying again", err);
            f->dac_back_at = now + 0.1;
        } else {
            f->dac_back_at = -1;
            f->changed(f->user, SIM_FAULT_DAC_BACK);
            auv_log_event("fault over: Modbus server back on %s", f->dac->address);
        }
    }
    for (int i = 0; i < SIM_FAULT_LINES; i++)
        if (f->reopen_at[i] >= 0 && now >= f->reopen_at[i]) reopen_line(f, i, now);
}
