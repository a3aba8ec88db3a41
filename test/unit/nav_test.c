/* Dead reckoning against synthetic tracks whose answer is known in closed form, fed
 * PD0 ensembles through pd0_velocity_over_ground the way procs/dvl feeds it. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <string.h>

#include <cmocka.h>

#include "nav/nav.h"
#include "pd0/pd0.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* One ensemble as procs/dvl gives it to dead reckoning. */
static bool update(nav_state *n, const pd0_ensemble *e, int64_t utime)
{
    nav_sample s = {.utime = utime, .heading_valid = e->has_attitude, .heading_deg = e->heading_deg};
    s.velocity_valid = pd0_velocity_over_ground(e, s.velocity);
    return nav_update(n, &s);
}

/* The example configuration's DVL section. */
static nav_config example_config(void)
{
    nav_config c = {.zero_heading = -3 * M_PI / 4, .angle_to_forward = 3 * M_PI / 4,
                    .offset_from_center = {0, 0.25, 0}, .start_pos = {1, 2, 0},
                    .lock_timeout_s = 2.0, .rate_time_constant_s = 0.3, .max_gap_us = 1000000};
    return c;
}

/* What a real DVL would send for a vehicle at world heading psi, centre velocity
 * v_vehicle (vehicle frame) and yaw rate w: ship-coordinate bottom velocities
 * rounded to mm/s, compass heading rounded to 0.01 degree. */
static pd0_ensemble dvl_sees(const nav_config *c, double psi, const double v_vehicle[2], double w,
                             int coord)
{
    pd0_ensemble e;
    memset(&e, 0, sizeof e);
    e.coord = coord;
    e.n_beams = 4;
    e.has_attitude = true;
    e.has_bottom_track = true;
    double h = fmod(c->zero_heading - c->angle_to_forward - psi, 2 * M_PI);
    if (h < 0)
        h += 2 * M_PI;
    e.heading_deg = round(h * 180 / M_PI * 100) / 100;
    /* The DVL point moves at v + w x r, seen in the DVL's frame (turned by -angle_to_forward). */
    const double *r = c->offset_from_center;
    double vd[2] = {v_vehicle[0] - w * r[1], v_vehicle[1] + w * r[0]};
    double ca = cos(c->angle_to_forward), sa = sin(c->angle_to_forward);
    double fwd = ca * vd[0] + sa * vd[1], left = -sa * vd[0] + ca * vd[1];
    double b[3];
    if (coord == PD0_COORD_SHIP) {
        b[0] = left;  /* bottom velocity, starboard: -(-left) */
        b[1] = -fwd;
        b[2] = 0.0;
    } else { /* earth: the DVL's motion in east/north by its compass heading, negated */
        double hd = e.heading_deg * M_PI / 180;
        double east = fwd * sin(hd) - left * cos(hd), north = fwd * cos(hd) + left * sin(hd);
        b[0] = -east;
        b[1] = -north;
        b[2] = 0.0;
    }
    for (int i = 0; i < 3; i++) {
        e.bt_velocity_mps[i] = round(b[i] * 1000) / 1000;
        e.bt_valid[i] = true;
    }
    e.bt_valid[3] = false; /* a 3-beam solution: no error velocity */
    return e;
}

static void test_heading_convention(void **state)
{
    (void)state;
    nav_config c = example_config();
    /* zero_heading - angle_to_forward = -3pi/2: world heading = pi/2 - compass, so
     * the example configuration's world frame has x east and y north. */
    assert_true(fabs(nav_heading(&c, 0.0) - M_PI / 2) < 1e-12);
    assert_true(fabs(nav_heading(&c, 90.0)) < 1e-12);
    assert_true(fabs(nav_heading(&c, 180.0) + M_PI / 2) < 1e-12);
    assert_true(fabs(nav_wrap(3 * M_PI) - M_PI) < 1e-12);
    assert_true(fabs(nav_wrap(-M_PI) - M_PI) < 1e-12);
}

/* A circle at constant speed, with the lever arm and the mounting angle. */
static void run_circle(int coord)
{
    nav_config c = example_config();
    nav_state n;
    nav_init(&n, &c);
    const double radius = 4.0, period = 60.0, omega = 2 * M_PI / period, speed = radius * omega;
    /* Centre of the circle so that the track starts at start_pos with heading psi0. */
    const double psi0 = 0.3;
    double cx = c.start_pos[0] - radius * cos(psi0 - M_PI / 2);
    double cy = c.start_pos[1] - radius * sin(psi0 - M_PI / 2);
    const double dt = 0.125; /* 8 Hz */
    double max_err = 0, max_rate_err = 0;
    for (int k = 0; k <= (int)(period / dt) + 1; k++) { /* ends a whole circle after start_pos */
        double t = k * dt;
        /* The vehicle passes start_pos at the second ensemble, where integration begins. */
        double psi = psi0 + omega * (t - dt);
        double v[2] = {speed, 0};
        pd0_ensemble e = dvl_sees(&c, psi, v, omega, coord);
        /* The first ensemble has no yaw rate yet, so no lever-arm correction: no velocity. */
        assert_true(update(&n, &e, (int64_t)llround(t * 1e6)) == (k > 0));
        double x = cx + radius * cos(psi - M_PI / 2), y = cy + radius * sin(psi - M_PI / 2);
        double err = k > 0 ? hypot(n.position[0] - x, n.position[1] - y) : 0.0;
        if (err > max_err)
            max_err = err;
        if (k > 0 && fabs(n.yaw_rate - omega) > max_rate_err)
            max_rate_err = fabs(n.yaw_rate - omega);
        assert_true(fabs(nav_wrap(n.heading - psi)) < 1e-3);
    }
    /* After a whole circle (25 m of track) the estimate is within 3 cm of the truth. */
    assert_true(max_err < 0.03);
    assert_true(max_rate_err < 0.02);
    assert_true(hypot(n.position[0] - c.start_pos[0], n.position[1] - c.start_pos[1]) < 0.03);
    assert_true(fabs(n.velocity_vehicle[0] - speed) < 0.003);
    assert_true(fabs(n.velocity_vehicle[1]) < 0.003);
}

static void test_circle_ship_frame(void **state)
{
    (void)state;
    run_circle(PD0_COORD_SHIP);
}

static void test_circle_earth_frame(void **state)
{
    (void)state;
    run_circle(PD0_COORD_EARTH);
}

/* Without the lever-arm correction the same track would be off: check the
 * correction matters, i.e. the test above can fail. */
static void test_lever_arm_matters(void **state)
{
    (void)state;
    nav_config c = example_config();
    nav_state n;
    nav_init(&n, &c);
    /* Turning on the spot: the centre does not move, the DVL point does. */
    const double omega = 0.5;
    for (int k = 0; k <= 80; k++) {
        double t = k * 0.125;
        double v[2] = {0, 0};
        pd0_ensemble e = dvl_sees(&c, omega * t, v, omega, PD0_COORD_SHIP);
        update(&n, &e, (int64_t)llround(t * 1e6));
        pd0_ensemble raw = e;
        double vd[3];
        assert_true(pd0_velocity_over_ground(&raw, vd));
        if (k > 2) /* the DVL itself moves at |w| |r| = 0.125 m/s */
            assert_true(fabs(hypot(vd[0], vd[1]) - omega * 0.25) < 0.003);
    }
    assert_true(hypot(n.position[0] - 1, n.position[1] - 2) < 0.02);
}

/* A straight line in beam coordinates: beam velocities from the inverse of the
 * Janus transformation (20 degrees, convex); 4 beams, then 3. */
static void test_beam_frame_straight_line(void **state)
{
    (void)state;
    for (int missing = -1; missing < 4; missing++) {
        nav_config c = {.zero_heading = 0, .angle_to_forward = 0, .lock_timeout_s = 2,
                        .rate_time_constant_s = 0.3, .max_gap_us = 1000000};
        nav_state n;
        nav_init(&n, &c);
        /* Vehicle moving forward at 0.5 m/s and left at 0.1 m/s, heading fixed at 0 (compass 0). */
        double s[3] = {0.1, -0.5, 0.0}; /* bottom: starboard = +0.1 (i.e. vehicle moves left), forward -0.5 */
        double th = 20 * M_PI / 180;
        /* X = (b1 - b2) / (2 sin th), Y = (b4 - b3) / (2 sin th), Z = (sum) / (4 cos th), E = 0 */
        double b1 = s[0] * sin(th) + s[2] * cos(th), b2 = -s[0] * sin(th) + s[2] * cos(th);
        double b4 = s[1] * sin(th) + s[2] * cos(th), b3 = -s[1] * sin(th) + s[2] * cos(th);
        double beams[4] = {b1, b2, b3, b4};
        for (int k = 0; k <= 80; k++) {
            pd0_ensemble e;
            memset(&e, 0, sizeof e);
            e.coord = PD0_COORD_BEAM;
            e.n_beams = 4;
            e.beam_angle_deg = 20;
            e.convex = true;
            e.has_attitude = true;
            e.has_bottom_track = true;
            for (int i = 0; i < 4; i++) {
                e.bt_velocity_mps[i] = beams[i];
                e.bt_valid[i] = i != missing;
            }
            assert_true(update(&n, &e, k * 125000));
        }
        /* 10 s: 5 m forward (world +x at heading 0), 1 m left (+y). */
        assert_true(fabs(n.position[0] - 5.0) < 1e-6);
        assert_true(fabs(n.position[1] - 1.0) < 1e-6);
    }
}

static void test_lock_loss(void **state)
{
    (void)state;
    nav_config c = example_config();
    nav_state n;
    nav_init(&n, &c);
    double v[2] = {1.0, 0};
    for (int k = 0; k <= 8; k++) {
        pd0_ensemble e = dvl_sees(&c, 0.0, v, 0.0, PD0_COORD_SHIP);
        update(&n, &e, k * 125000);
    }
    assert_true(fabs(n.position[0] - 1.875) < 0.01); /* 7/8 s at 1 m/s from x = 1: the first ensemble gives no velocity */
    /* Bottom lost: no velocity, the position holds, and expires after lock_timeout. */
    pd0_ensemble lost = dvl_sees(&c, 0.0, v, 0.0, PD0_COORD_SHIP);
    lost.bt_valid[0] = false;
    double held = n.position[0];
    for (int k = 9; k <= 40; k++) {
        assert_false(update(&n, &lost, k * 125000));
        assert_false(n.velocity_valid);
        assert_true(n.position[0] == held);
    }
    assert_false(n.position_valid); /* 4 s without lock > 2 s */
    lost.has_bottom_track = false;
    assert_false(update(&n, &lost, 41 * 125000));
    /* Lock again: position valid, integration restarts without the gap's guess. */
    pd0_ensemble e = dvl_sees(&c, 0.0, v, 0.0, PD0_COORD_SHIP);
    assert_true(update(&n, &e, 42 * 125000));
    assert_true(n.position_valid);
    assert_true(n.position[0] == held);
    update(&n, &e, 43 * 125000);
    assert_true(fabs(n.position[0] - held - 0.125) < 0.002);
    /* No samples at all: ageing clears both. */
    nav_age(&n, 43 * 125000 + 5000000);
    assert_false(n.velocity_valid);
    assert_false(n.position_valid);
}

/* A short dropout (an ensemble without lock, or none at all) loses no distance:
 * integration bridges from the last locked sample when it is within max_gap. */
static void test_short_dropouts_keep_the_distance(void **state)
{
    (void)state;
    nav_config c = example_config();
    nav_state n;
    nav_init(&n, &c);
    double v[2] = {0.5, 0};
    pd0_ensemble locked = dvl_sees(&c, 0.0, v, 0.0, PD0_COORD_SHIP);
    pd0_ensemble unlocked = locked;
    unlocked.bt_valid[0] = unlocked.bt_valid[1] = false;
    update(&n, &locked, -250000); /* two headings give the yaw rate the lever arm needs */
    update(&n, &locked, -125000);
    update(&n, &locked, 0);
    double x0 = n.position[0];
    for (int k = 1; k <= 81; k++) {
        if (k % 7 == 3) continue;                                     /* an ensemble lost on the line */
        update(&n, k % 5 == 2 ? &unlocked : &locked, k * 125000); /* one without bottom lock */
    }
    /* 81/8 s at 0.5 m/s, whatever was lost on the way (the DVL's mm/s rounding aside) */
    double moved = n.position[0] - x0;
    assert_true(fabs(moved - 81 * 0.125 * 0.5) < 0.015);
    /* A gap longer than max_gap is not guessed across. */
    update(&n, &locked, 81 * 125000 + 3000000);
    assert_true(n.position[0] - x0 == moved);
}

static void test_rate_filter(void **state)
{
    (void)state;
    nav_rate r;
    nav_rate_init(&r, 0.5);
    assert_true(nav_rate_update(&r, 1.0, 0) == 0.0);
    /* A ramp of 0.2 per second: exact from the first difference on. */
    for (int k = 1; k <= 20; k++)
        assert_true(fabs(nav_rate_update(&r, 1.0 + 0.2 * k * 0.1, k * 100000) - 0.2) < 1e-9);
    /* A step is smoothed, not passed through as a spike. */
    double after_step = nav_rate_update(&r, 10.0, 21 * 100000);
    assert_true(after_step < 0.2 + (10.0 - 1.4) / 0.1 * 0.5);
    /* Angles wrap: from +179 to -179 degrees is +2 degrees. */
    nav_rate a;
    nav_rate_init(&a, 0.0);
    nav_rate_update_angle(&a, 179 * M_PI / 180, 0);
    double w = nav_rate_update_angle(&a, -179 * M_PI / 180, 1000000);
    assert_true(fabs(w - 2 * M_PI / 180) < 1e-9);
    /* Headings read in one batch, microseconds apart: no rate from their difference;
     * the next one far enough on spans them. */
    nav_rate b;
    nav_rate_init(&b, 0.0);
    nav_rate_update_angle(&b, 0.0, 0);
    assert_true(fabs(nav_rate_update_angle(&b, 0.05, 125000) - 0.4) < 1e-9);
    assert_true(fabs(nav_rate_update_angle(&b, 0.10, 125100) - 0.4) < 1e-9);
    assert_true(fabs(nav_rate_update_angle(&b, 0.15, 125200) - 0.4) < 1e-9);
    assert_true(fabs(nav_rate_update_angle(&b, 0.20, 500000) - 0.4) < 1e-9);
    /* Out-of-order time does not divide by zero. */
    double same = nav_rate_update_angle(&a, 0.0, 1000000);
    assert_true(isfinite(same));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_heading_convention),
        cmocka_unit_test(test_circle_ship_frame),
        cmocka_unit_test(test_circle_earth_frame),
        cmocka_unit_test(test_lever_arm_matters),
        cmocka_unit_test(test_beam_frame_straight_line),
        cmocka_unit_test(test_lock_loss),
        cmocka_unit_test(test_short_dropouts_keep_the_distance),
        cmocka_unit_test(test_rate_filter),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
