#include "world.h"

#include <math.h>
#include <stdio.h>
#include <string.h>


int sim_world_load(sim_world *w, const auv_config *cfg, uint32_t seed, char *err, size_t errlen)
{
    memset(w, 0, sizeof *w);
    auv_pool_defaults(&w->pool);
    if (auv_pool_from_config(cfg, &w->pool, err, errlen)) return -1;
    if (auv_dynamics_load(&w->dynamics, cfg, err, errlen)) return -1;
    if (auv_thrusters_load(&w->thrusters, cfg, err, errlen)) return -1;

    auv_config_reader s;
    auv_config_reader_init(&s, cfg);
    double start[3] = {0, 0, 0};
    auv_config_read_vec3(&s, "dvl.start_pos", start, start);
    auv_config_read_vec3(&s, "sim.start_position", start, w->body.position);
    w->body.heading = auv_dynamics_wrap_angle(auv_config_read_real(&s, "sim.start_heading", 0));
    /* A vehicle already moving (body frame), for tests of the devices' geometry. */
    double nu[3];
    auv_config_read_vec3(&s, "sim.start_velocity", (const double[3]){0, 0, 0}, nu);
    memcpy(w->body.nu, nu, sizeof nu);
    w->body.nu[3] = auv_config_read_real(&s, "sim.start_yaw_rate", 0);
    if (w->body.position[2] > 0 || w->body.position[2] < -w->pool.depth ||
        !auv_pool_over_floor(&w->pool, w->body.position))
        auv_config_reader_fail(&s, "sim.start_position", "[%g, %g, %g] is not in the pool's water",
                               w->body.position[0], w->body.position[1], w->body.position[2]);
    w->markers_loaded = (int)auv_config_read_real_in(&s, "dropper.markers", 2, 0, SIM_MAX_MARKERS);
    const double offset[3] = {0, 0, -0.15};
    auv_config_read_vec3(&s, "sim.dropper_offset", offset, w->dropper_offset);
    w->marker_sink_speed = auv_config_read_real_in(&s, "sim.marker_sink_speed", 0.5, 0.01, 100);
    w->marker_drag_time = auv_config_read_real_in(&s, "sim.marker_drag_time", 0.3, 0.001, 100);
    const double still[3] = {0, 0, 0};
    auv_config_read_vec3(&s, "sim.current", still, w->current_mean);
    w->current_gust = auv_config_read_real_in(&s, "sim.current_gust", 0, 0, 5);
    w->current_tau = auv_config_read_real_in(&s, "sim.current_tau", 30, 0.1, 1e6);
    w->thruster_tau = auv_config_read_real_in(&s, "sim.thruster_tau", 0, 0, 10);
    w->thruster_dead_band = auv_config_read_real_in(&s, "sim.thruster_dead_band", 0, 0, 100);
    for (int i = 0; i < 3; i++)
        if (!(fabs(w->current_mean[i]) <= 5))
            auv_config_reader_fail(&s, "sim.current", "[%g, %g, %g]: each component must be within 5 m/s",
                                   w->current_mean[0], w->current_mean[1], w->current_mean[2]);
    w->current_noise = sim_noise_new(seed, "current");
    /* The gust starts from its own stationary spread, not from still water. */
    for (int i = 0; i < 3; i++) w->gust[i] = sim_noise_gauss(w->current_noise, w->current_gust);
    for (int i = 0; i < 3; i++) w->body.current[i] = w->current_mean[i] + w->gust[i];
    /* The hull's rocking: the dynamics are level (four degrees of freedom); the devices that
     * see attitude (the DVL's beams and tilt sensors) see this. */
    w->sway_sigma = auv_config_read_real_in(&s, "sim.hull_sway", 0, 0, 30) * M_PI / 180;
    w->sway_tau = auv_config_read_real_in(&s, "sim.hull_sway_tau", 3, 0.1, 1e6);
    w->sway_noise = sim_noise_new(seed, "hull sway");
    for (int i = 0; i < 2; i++) w->sway[i] = sim_noise_gauss(w->sway_noise, w->sway_sigma);
    return auv_config_reader_status(&s, err, errlen);
}

void sim_world_free(sim_world *w)
{
    sim_noise_free(w->current_noise);
    sim_noise_free(w->sway_noise);
    w->current_noise = w->sway_noise = NULL;
}

void sim_world_set_outputs(sim_world *w, const double *volts_by_channel, size_t n_channels)
{
    auv_thrusters_from_outputs(&w->thrusters, volts_by_channel, n_channels, w->force_asked);
    for (size_t i = 0; i < w->thrusters.n; i++)
        if (fabs(w->force_asked[i]) < w->thruster_dead_band) w->force_asked[i] = 0;
    if (w->thruster_tau <= 0) {
        memcpy(w->force, w->force_asked, sizeof w->force);
        auv_thrusters_wrench(&w->thrusters, w->force, w->wrench);
    }
}

void sim_world_thrusters_dead(sim_world *w)
{
    memset(w->force_asked, 0, sizeof w->force_asked);
    memset(w->force, 0, sizeof w->force);
    memset(w->wrench, 0, sizeof w->wrench);
}

/* The water's gust, one step of a first-order Gauss-Markov process. */
static void step_current(sim_world *w, double h)
{
    sim_noise_markov_step(w->current_noise, w->gust, 3, w->current_gust, w->current_tau, h);
    for (int i = 0; i < 3; i++) w->body.current[i] = w->current_mean[i] + w->gust[i];
}

/* The thrusters spin up and down toward what they are asked, first order. */
static void step_thrusters(sim_world *w, double h)
{
    if (w->thruster_tau <= 0) return;
    double k = 1 - exp(-h / w->thruster_tau);
    for (size_t i = 0; i < w->thrusters.n; i++) w->force[i] += (w->force_asked[i] - w->force[i]) * k;
    auv_thrusters_wrench(&w->thrusters, w->force, w->wrench);
}

static void step_marker(sim_world *w, sim_marker *m, double h)
{
    if (m->landed) return;
    /* Drag pulls the marker toward its terminal velocity: straight down at the sink speed. */
    double k = 1.0 - exp(-h / w->marker_drag_time);
    double terminal[3] = {0, 0, -w->marker_sink_speed};
    for (int i = 0; i < 3; i++) {
        m->velocity[i] += (terminal[i] - m->velocity[i]) * k;
        m->position[i] += m->velocity[i] * h;
    }
    double floor_z = auv_pool_floor_z(&w->pool);
    if (m->position[2] <= floor_z) {
        m->position[2] = floor_z;
        memset(m->velocity, 0, sizeof m->velocity);
        m->landed = true;
        m->land_time = w->time;
        m->bin = auv_pool_bin_at(&w->pool, m->position);
    }
}

void sim_world_step(sim_world *w)
{
    double h = w->dynamics.step;
    step_current(w, h);
    sim_noise_markov_step(w->sway_noise, w->sway, 2, w->sway_sigma, w->sway_tau, h);
    step_thrusters(w, h);
    auv_dynamics_step(&w->dynamics, &w->body, w->wrench, h);
    /* The floor and the walls stop the vehicle, as they would. */
    double floor_z = auv_pool_floor_z(&w->pool);
    if (w->body.position[2] < floor_z) {
        w->body.position[2] = floor_z;
        if (w->body.nu[2] < 0) w->body.nu[2] = 0;
    }
    double v[3];
    auv_dynamics_world_velocity(&w->body, v);
    bool hit = false;
    for (int i = 0; i < 2; i++) {
        double lo = w->pool.min_corner[i], hi = lo + w->pool.size[i];
        if ((w->body.position[i] < lo && v[i] < 0) || (w->body.position[i] > hi && v[i] > 0)) {
            v[i] = 0; /* the wall takes the speed toward it */
            hit = true;
        }
        if (w->body.position[i] < lo) w->body.position[i] = lo;
        if (w->body.position[i] > hi) w->body.position[i] = hi;
    }
    if (hit) {
        double c = cos(w->body.heading), s = sin(w->body.heading);
        w->body.nu[0] = c * v[0] + s * v[1];
        w->body.nu[1] = -s * v[0] + c * v[1];
    }
    w->time += h;
    for (size_t i = 0; i < w->n_markers; i++) step_marker(w, &w->markers[i], h);
}

bool sim_world_drop(sim_world *w)
{
    if (w->markers_loaded <= 0 || w->n_markers >= SIM_MAX_MARKERS) return false;
    sim_marker *m = &w->markers[w->n_markers++];
    memset(m, 0, sizeof *m);
    sim_world_point(w, w->dropper_offset, m->position);
    sim_world_point_velocity(w, w->dropper_offset, m->velocity);
    m->bin = -1;
    m->drop_time = w->time;
    w->markers_loaded--;
    return true;
}

void sim_world_velocity(const sim_world *w, double v[3]) { auv_dynamics_world_velocity(&w->body, v); }

void sim_world_point(const sim_world *w, const double lever[3], double p[3])
{
    double c = cos(w->body.heading), s = sin(w->body.heading);
    p[0] = w->body.position[0] + c * lever[0] - s * lever[1];
    p[1] = w->body.position[1] + s * lever[0] + c * lever[1];
    p[2] = w->body.position[2] + lever[2];
}

void sim_world_point_velocity(const sim_world *w, const double lever[3], double v[3])
{
    sim_world_velocity(w, v);
    /* omega x r with omega = (0, 0, r) and r the lever arm turned into the world */
    double c = cos(w->body.heading), s = sin(w->body.heading);
    double rx = c * lever[0] - s * lever[1], ry = s * lever[0] + c * lever[1];
    double yaw_rate = w->body.nu[3];
    v[0] += -yaw_rate * ry;
    v[1] += yaw_rate * rx;
}

double sim_world_altitude(const sim_world *w, const double lever[3])
{
    double p[3];
    sim_world_point(w, lever, p);
    return p[2] - auv_pool_floor_z(&w->pool);
}
