#include "truth.h"

#include <string.h>

#include <auv_sim_truth_t.h>

void sim_truth_publish(lcm_t *lcm, const sim_world *w, int64_t utime)
{
    auv_sim_truth_t t;
    memset(&t, 0, sizeof t);
    double mx[SIM_MAX_MARKERS], my[SIM_MAX_MARKERS], mz[SIM_MAX_MARKERS];
    int8_t landed[SIM_MAX_MARKERS];
    int32_t bin[SIM_MAX_MARKERS];
    t.utime = utime;
    memcpy(t.position, w->body.position, sizeof t.position);
    sim_world_velocity(w, t.velocity);
    t.heading = w->body.heading;
    t.angular_velocity = w->body.nu[3];
    t.altitude = w->body.position[2] - auv_pool_floor_z(&w->pool);
    for (size_t i = 0; i < 4 && i < w->thrusters.n; i++) t.thrust[i] = w->force[i];
    t.n_markers = (int32_t)w->n_markers;
    for (size_t i = 0; i < w->n_markers; i++) {
        mx[i] = w->markers[i].position[0];
        my[i] = w->markers[i].position[1];
        mz[i] = w->markers[i].position[2];
        landed[i] = w->markers[i].landed;
        bin[i] = w->markers[i].bin;
    }
    t.marker_x = mx;
    t.marker_y = my;
    t.marker_z = mz;
    t.marker_landed = landed;
    t.marker_bin = bin;
    t.markers_left = w->markers_loaded;
    memcpy(t.pinger, w->pool.pinger, sizeof t.pinger);
    t.sim_time = w->time;
    memcpy(t.body_velocity, w->body.nu, sizeof t.body_velocity);
    memcpy(t.wrench, w->wrench, sizeof t.wrench);
    auv_sim_truth_t_publish(lcm, "SIM_TRUTH", &t);
}
