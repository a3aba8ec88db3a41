#include "dvl_device.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "log/log.h"
#include "pd0/pd0.h"

static int parse_coord(const char *s)
{
    if (!strcmp(s, "beam")) return PD0_COORD_BEAM;
    if (!strcmp(s, "instrument")) return PD0_COORD_INSTRUMENT;
    if (!strcmp(s, "ship")) return PD0_COORD_SHIP;
    if (!strcmp(s, "earth")) return PD0_COORD_EARTH;
    return -1;
}

/* The instrument's true mounting: the dvl section's, unless sim.dvl_zero_heading or
 * sim.dvl_angle_to_forward set another, so that a run shows what a miscalibrated vehicle
 * records (script/auv-calibrate dvl must recover them, docs/calibration.md). */
static void read_true_mount(auv_config_reader *s, sim_dvl *d)
{
    double zero_heading = auv_config_read_real(s, "dvl.zero_heading", 0);
    double angle_to_forward = auv_config_read_real(s, "dvl.angle_to_forward", 0);
    d->zero_heading = auv_config_read_real(s, "sim.dvl_zero_heading", zero_heading);
    d->angle_to_forward = auv_config_read_real(s, "sim.dvl_angle_to_forward", angle_to_forward);
}

int sim_dvl_init(sim_dvl *d, const auv_config *cfg, uint32_t seed, char *err, size_t errlen)
{
    memset(d, 0, sizeof *d);
    auv_config_reader s;
    auv_config_reader_init(&s, cfg);
    d->period = 1.0 / auv_config_read_real_in(&s, "sim.dvl_rate", 8.0, 0.1, 100);
    const char *coord = auv_config_read_string(&s, "sim.dvl_coord", "instrument");
    d->coord = parse_coord(coord);
    if (d->coord < 0 || d->coord == PD0_COORD_BEAM)
        auv_config_reader_fail(&s, "sim.dvl_coord", "\"%s\", expected \"instrument\", \"ship\" or \"earth\"", coord);
    d->beam_angle_deg = (int)auv_config_read_real(&s, "sim.dvl_beam_angle", 20);
    if (d->beam_angle_deg != 15 && d->beam_angle_deg != 20 && d->beam_angle_deg != 30)
        auv_config_reader_fail(&s, "sim.dvl_beam_angle", "%d, expected 15, 20 or 30 degrees", d->beam_angle_deg);
    read_true_mount(&s, d);
    const double zero[3] = {0, 0, 0};
    auv_config_read_vec3(&s, "dvl.offset_from_center", zero, d->offset);
    d->velocity_noise = auv_config_read_real_in(&s, "sim.dvl_velocity_noise", 0.003, 0, 1);
    d->range_noise = auv_config_read_real_in(&s, "sim.dvl_range_noise", 0.01, 0, 1);
    d->heading_noise = auv_config_read_real_in(&s, "sim.dvl_heading_noise", 0.002, 0, 1);
    d->dropout = auv_config_read_real_in(&s, "sim.dvl_dropout", 0.01, 0, 1);
    d->beam_dropout = auv_config_read_real_in(&s, "sim.dvl_beam_dropout", 0.02, 0, 1);
    d->min_range = auv_config_read_real_in(&s, "sim.dvl_min_range", 0.5, 0, 1000);
    d->max_range = auv_config_read_real_in(&s, "sim.dvl_max_range", 30, 0, 1000);
    d->weak_loss = auv_config_read_real_in(&s, "sim.dvl_weak_beam_loss", 0, 0, 1);
    d->weak_outlier = auv_config_read_real_in(&s, "sim.dvl_weak_beam_outlier", 0, 0, 1);
    d->tilt_limit = auv_config_read_real_in(&s, "sim.dvl_tilt_limit", 90, 0, 90) * M_PI / 180;
    if (auv_config_reader_status(&s, err, errlen)) return -1;
    if (sim_pty_open(&d->pty, "dvl", err, errlen)) return -1;
    d->noise = sim_noise_new(seed, "dvl");
    d->digest = 0xcbf29ce484222325ull;
    return 0;
}

void sim_dvl_free(sim_dvl *d)
{
    sim_pty_close(&d->pty);
    sim_noise_free(d->noise);
    d->noise = NULL;
}

static void on_command(sim_dvl *d, const char *line)
{
    d->commands++;
    /* The Workhorse's commands are two letters and arguments; CS starts pinging, CZ powers down. */
    char word[3] = {0};
    for (int i = 0; i < 2 && line[i]; i++) word[i] = (char)toupper((unsigned char)line[i]);
    if (!strcmp(word, "CS")) {
        if (!d->pinging) auv_info("dvl: start pinging (%s)", d->pty.path);
        d->pinging = true;
    } else if (!strcmp(word, "CZ")) {
        auv_info("dvl: power down (%s)", d->pty.path);
        d->pinging = false;
    }
}

void sim_dvl_on_input(sim_dvl *d)
{
    char buf[256];
    size_t n;
    while ((n = sim_pty_read(&d->pty, buf, sizeof buf)) > 0) {
        for (size_t i = 0; i < n; i++) {
            char c = buf[i];
            if (c == '\r' || c == '\n') {
                d->command[d->command_len] = 0;
                if (d->command_len) on_command(d, d->command);
                d->command_len = 0;
            } else if (d->command_len + 1 < sizeof d->command) {
                d->command[d->command_len++] = c;
            }
        }
    }
}

/* The instrument's forward axis (Y, beam 4 to beam 3) points angle_to_forward
 * counter-clockwise from the vehicle's forward. Its compass measures that
 * axis clockwise from north, and north lies at the world angle zero_heading,
 * so compass = zero_heading - (heading + angle_to_forward): the inverse of
 * lib/nav's heading = zero_heading - angle_to_forward - compass. */
/* A world-frame vector (x east, y north, z up) into the frame whose forward axis points
 * at the world angle fwd: starboard, forward, up. */
static void to_frame(double fwd, const double world[3], double out[3])
{
    double c = cos(fwd), s = sin(fwd);
    out[0] = s * world[0] - c * world[1];
    out[1] = c * world[0] + s * world[1];
    out[2] = world[2];
}

void sim_dvl_measure(const sim_dvl *d, const sim_world *w, int coord, double velocity[3], double *heading_deg)
{
    double v[3];
    sim_world_point_velocity(w, d->offset, v);
    /* The bottom's velocity relative to the instrument. */
    double b[3] = {-v[0], -v[1], -v[2]};
    double yaw = w->body.heading + d->angle_to_forward;
    if (heading_deg) {
        double h = fmod((d->zero_heading - yaw) * 180.0 / M_PI, 360.0);
        *heading_deg = h < 0 ? h + 360.0 : h;
    }
    /* Earth: east and north, north at zero_heading. Instrument and ship (heading
     * alignment 0, no tilt): starboard and forward of the instrument. Z up. */
    to_frame(coord == PD0_COORD_EARTH ? d->zero_heading : yaw, b, velocity);
}

/* The Janus beams' horizontal directions, instrument frame (X starboard, Y forward):
 * beam 1 starboard, 2 port, 3 forward, 4 aft; and which way the hull's pitch (bow up)
 * and roll (starboard down) tilt each further from the vertical. */
static const double BEAM_DIRECTION[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
static const double BEAM_TILT[4][2] = {{0, -1}, {0, 1}, {1, 0}, {-1, 0}}; /* per pitch, per roll */

enum { BEAM_GOOD, BEAM_LOST, BEAM_OUTLIER };

/* Each beam's fate this ensemble: weak where its footprint is on a bin's dark interior or
 * the hull tilts it past the limit, and a weak one may be lost or give an outlier.
 * Returns how many are lost. Nothing is drawn when weak beams cannot fail (the kind pool). */
static int beam_faults(sim_dvl *d, const sim_world *w, double altitude, int fate[4])
{
    int lost = 0;
    for (int i = 0; i < 4; i++) fate[i] = BEAM_GOOD;
    if (d->weak_loss <= 0 && d->weak_outlier <= 0) return 0;
    double p[3];
    sim_world_point(w, d->offset, p);
    double yaw = w->body.heading + d->angle_to_forward, c = cos(yaw), s = sin(yaw);
    double alpha = d->beam_angle_deg * M_PI / 180;
    for (int i = 0; i < 4; i++) {
        double tilt = BEAM_TILT[i][0] * w->sway[0] + BEAM_TILT[i][1] * w->sway[1];
        double incidence = alpha + tilt, reach = altitude * tan(fmin(incidence, 1.5));
        /* starboard is (s, -c), forward (c, s) in the world */
        double foot[2] = {p[0] + reach * (BEAM_DIRECTION[i][0] * s + BEAM_DIRECTION[i][1] * c),
                          p[1] + reach * (-BEAM_DIRECTION[i][0] * c + BEAM_DIRECTION[i][1] * s)};
        bool weak = tilt > d->tilt_limit || auv_pool_bin_interior_at(&w->pool, foot) >= 0;
        if (!weak) continue;
        if (sim_noise_chance(d->noise, d->weak_loss)) {
            fate[i] = BEAM_LOST;
            lost++;
        } else if (sim_noise_chance(d->noise, d->weak_outlier)) {
            fate[i] = BEAM_OUTLIER;
        }
    }
    return lost;
}

/* An outlier beam: its return came off something else (the bin's inside, a side lobe),
 * so the solution is off along that beam, by 0.1 to 0.5 m/s either way, and the four
 * beams no longer agree (the error velocity shows half of it). */
static void add_outlier(sim_dvl *d, const sim_world *w, int beam, pd0_encode_input *e)
{
    double error = (0.1 + 0.4 * sim_noise_uniform(d->noise)) * (sim_noise_chance(d->noise, 0.5) ? 1 : -1);
    double yaw = w->body.heading + d->angle_to_forward, c = cos(yaw), s = sin(yaw);
    double world[3] = {error * (BEAM_DIRECTION[beam][0] * s + BEAM_DIRECTION[beam][1] * c),
                       error * (-BEAM_DIRECTION[beam][0] * c + BEAM_DIRECTION[beam][1] * s), 0};
    double v[3];
    to_frame(d->coord == PD0_COORD_EARTH ? d->zero_heading : yaw, world, v);
    for (int i = 0; i < 3; i++) e->bt_velocity[i] += v[i];
    e->bt_velocity[3] += error / 2;
    e->bt_range[beam] *= 0.7 + 0.6 * sim_noise_uniform(d->noise);
    d->outliers++;
}

void sim_dvl_update(sim_dvl *d, const sim_world *w, int64_t utime)
{
    if (w->time + 1e-9 < d->next_time) return;
    d->next_time += d->period;
    if (d->next_time < w->time) d->next_time = w->time + d->period; /* after a stall: no burst */
    if (!d->pinging) return;

    pd0_encode_input e;
    memset(&e, 0, sizeof e);
    e.ensemble = ++d->ensemble & 0xffffff;
    e.coord = d->coord;
    e.looking_up = false;
    e.beam_angle_deg = d->beam_angle_deg;
    double velocity[3], heading;
    sim_dvl_measure(d, w, d->coord, velocity, &heading);
    e.heading_deg = heading + sim_noise_gauss(d->noise, d->heading_noise * 180.0 / M_PI);
    e.pitch_deg = w->sway[0] * 180 / M_PI + sim_noise_gauss(d->noise, 0.05);
    e.roll_deg = w->sway[1] * 180 / M_PI + sim_noise_gauss(d->noise, 0.05);
    e.temperature_c = 24.0 + sim_noise_gauss(d->noise, 0.02);
    e.salinity_ppt = 0;
    e.sound_speed = w->pool.sound_speed;
    double p[3];
    sim_world_point(w, d->offset, p);
    e.transducer_depth = -p[2] > 0 ? -p[2] : 0;
    time_t secs = (time_t)(utime / 1000000);
    struct tm tm;
    gmtime_r(&secs, &tm);
    e.year = tm.tm_year + 1900;
    e.month = tm.tm_mon + 1;
    e.day = tm.tm_mday;
    e.hour = tm.tm_hour;
    e.minute = tm.tm_min;
    e.second = tm.tm_sec;
    e.hundredths = (int)((utime % 1000000) / 10000);

    e.has_bottom_track = true;
    double altitude = sim_world_altitude(w, d->offset);
    bool lock = altitude >= d->min_range && altitude <= d->max_range && !sim_noise_chance(d->noise, d->dropout);
    if (w->time < d->no_lock_until) lock = false;
    int fate[4];
    if (lock && beam_faults(d, w, altitude, fate) >= 2) lock = false; /* no solution from two beams */
    if (lock) {
        for (int i = 0; i < 3; i++) {
            e.bt_velocity[i] = velocity[i] + sim_noise_gauss(d->noise, d->velocity_noise);
            e.bt_valid[i] = true;
        }
        e.bt_velocity[3] = sim_noise_gauss(d->noise, d->velocity_noise);
        e.bt_valid[3] = true;
        int lost = sim_noise_chance(d->noise, d->beam_dropout) ? (int)(sim_noise_uniform(d->noise) * 4) : -1;
        for (int i = 0; i < 4; i++)
            if (fate[i] == BEAM_LOST) lost = i;
        for (int i = 0; i < 4; i++) e.bt_range[i] = i == lost ? 0 : altitude + sim_noise_gauss(d->noise, d->range_noise);
        for (int i = 0; i < 4; i++)
            if (fate[i] == BEAM_OUTLIER && i != lost) add_outlier(d, w, i, &e);
        if (lost >= 0) e.bt_valid[3] = false; /* a 3-beam solution has no error velocity */
    } else {
        d->lost_lock++;
    }
    const double measured[] = {e.heading_deg, e.pitch_deg, e.roll_deg, e.bt_velocity[0], e.bt_velocity[1],
                               e.bt_velocity[2], e.bt_velocity[3], e.bt_range[0], e.bt_range[1], e.bt_range[2],
                               e.bt_range[3]};
    const uint8_t *m = (const uint8_t *)measured;
    for (size_t i = 0; i < sizeof measured; i++) d->digest = (d->digest ^ m[i]) * 0x100000001b3ull;
    uint8_t buf[PD0_ENCODED_BYTES];
    size_t n = pd0_encode(&e, buf, sizeof buf);
    sim_pty_write(&d->pty, buf, n);
    d->sent++;
}
