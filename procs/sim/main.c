/* auv-sim: the vehicle and its pool behind the real device protocols
 * (docs/simulator.md). */
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "clock/clock.h"
#include "log/log.h"
#include "sim.h"

typedef struct {
    double free_run;   /* --free-run SECONDS: the benchmark's mode */
    int render_bench;  /* --render-bench FRAMES */
} options;

static int on_option(void *user, const char *opt, const char *arg)
{
    options *o = user;
    if (!strcmp(opt, "--free-run")) {
        char *end;
        o->free_run = arg ? strtod(arg, &end) : 0;
        if (!arg || *end || !(o->free_run > 0)) {
            fprintf(stderr, "auv-sim: --free-run needs a positive number of seconds\n");
            return -1;
        }
        return 2;
    }
    if (!strcmp(opt, "--render-bench")) {
        o->render_bench = arg ? atoi(arg) : 0;
        if (o->render_bench <= 0) {
            fprintf(stderr, "auv-sim: --render-bench needs a positive number of frames\n");
            return -1;
        }
        return 2;
    }
    return 0;
}

static int render_bench(sim_ctx *s, int frames)
{
    int w, h;
    double wall = sim_cameras_render_bench(s->cameras, frames, &w, &h);
    if (wall <= 0) return 70;
    printf("{\"frames\": %d, \"width\": %d, \"height\": %d, \"scale\": %g, \"wall_s\": %.6f, \"fps\": %.1f}\n", frames,
           w, h, sim_cameras_scale(s->cameras), wall, frames / wall);
    return 0;
}

static void on_tick(auv_proc *p, void *user)
{
    (void)p;
    sim_tick(user);
}

int main(int argc, char **argv)
{
    options opt = {0};
    auv_proc_spec spec = {
        .no_journal = true,
        .name = "sim",
        .summary = "the simulated vehicle and pool: PD0 DVL, altimeter and acoustics on pseudo-terminals, "
                   "the DAC as a Modbus TCP server, camera frames, SIM_TRUTH",
        .options_help = "  --free-run SECONDS    simulate SECONDS as fast as possible, print the rate, exit\n"
                        "  --render-bench N      render N 640x480 down-camera frames, print the rate, exit\n",
        .option = on_option,
        .user = &opt,
    };
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p) return status;
    static sim_ctx s;
    if (sim_setup(&s, p)) {
        auv_proc_free(p);
        return 78;
    }
    if (opt.render_bench > 0) {
        status = render_bench(&s, opt.render_bench);
    } else if (opt.free_run > 0) {
        double wall = sim_free_run(&s, opt.free_run);
        printf("{\"simulated_s\": %.3f, \"wall_s\": %.6f, \"ratio\": %.1f, \"steps\": %lld, \"dvl_ensembles\": %llu, "
               "\"digest\": \"%016llx%016llx%016llx\"}\n",
               s.world.time, wall, s.world.time / wall, (long long)*s.steps, (unsigned long long)s.dvl.sent,
               (unsigned long long)s.dvl.digest, (unsigned long long)s.altimeter.pty.digest,
               (unsigned long long)s.acoustics.pty.digest);
        status = 0;
    } else {
        sim_watch_dvl(&s);
        sim_watch_dac(&s);
        /* About one pass per wall millisecond, whatever the warp. */
        auv_proc_add_timer(p, (int64_t)(1000 * auv_clock_warp()), on_tick, &s);
        auv_proc_set_state(p, 1, "ok");
        status = auv_proc_run(p);
    }
    sim_teardown(&s);
    auv_proc_free(p);
    return status;
}
