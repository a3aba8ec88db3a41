/* lib/control in a closed loop with lib/dynamics and lib/thruster, in-process:
 * the controller at 20 Hz, the thrusters' allocation and saturation between
 * them, the rigid-body model integrated in between. */
#include <cstdarg>
#include <cstddef>
#include <csetjmp>
#include <cstdint>
extern "C" {
#include <cmocka.h>
}

#include "control/control.h"
#include "dynamics/dynamics.h"
#include "thruster/thruster.h"
#include "vehicle_fixture.h"

#include <cmath>
#include <cstring>
#include <limits>

namespace {

struct Standing {
    double horizontal, depth, disturbance_x;
};

const double CONTROL_PERIOD = 0.05; /* 20 Hz, the propulsion process's slowest rate */

struct Loop {
    auv_control_params params;
    auv_controller ctl;
    auv_thrusters thr;
    auv_dynamics_params plant; /* the "real" vehicle: not the controller's model */
    auv_body_state body;
    double time = 0;
};

void loop_init(Loop *l, double x, double y, double z, double heading)
{
    auv_control_defaults(&l->params);
    char err[300];
    assert_int_equal(auv_control_check(&l->params, err, sizeof err), 0);
    auv_control_init(&l->ctl, &l->params);
    /* The controller's model is never exact: the vehicle it drives is heavier,
     * draggier and more buoyant than it believes. */
    l->plant = l->params.model;
    l->plant.mass *= 1.15;
    l->plant.inertia *= 1.2;
    for (int i = 0; i < 4; i++) {
        l->plant.linear_drag[i] *= 1.3;
        l->plant.quadratic_drag[i] *= 1.3;
    }
    l->plant.buoyancy += 1.5;
    fixture_vehicle_thrusters(&l->thr);
    assert_int_equal(auv_thrusters_init(&l->thr, err, sizeof err), 0);
    std::memset(&l->body, 0, sizeof l->body);
    l->body.position[0] = x;
    l->body.position[1] = y;
    l->body.position[2] = z;
    l->body.heading = heading;
}

/* What the controller sees: the true state (the estimator is not under test here). */
void observe(const auv_body_state *b, auv_control_state *s)
{
    std::memcpy(s->position, b->position, sizeof s->position);
    auv_dynamics_world_velocity(b, s->velocity);
    s->heading = b->heading;
    s->yaw_rate = b->nu[3];
}

double now_of(const Loop *l) { return l->time + 1; /* state times start at 1 s: 0 reads as none */ }

/* One control period: what the thrusters really deliver drives the model. */
void loop_step(Loop *l, auv_control_output *out)
{
    auv_control_state s;
    observe(&l->body, &s);
    s.time = now_of(l);
    auv_control_update(&l->ctl, &s, out);
    auv_thrust_cmd cmd;
    auv_thrusters_command(&l->thr, out->wrench, &cmd);
    double delivered[4];
    auv_thrusters_wrench(&l->thr, cmd.force, delivered);
    auv_dynamics_advance(&l->plant, &l->body, delivered, CONTROL_PERIOD);
    l->time += CONTROL_PERIOD;
}

double deg(double rad) { return rad * 180 / M_PI; }

/* Reaches a waypoint 5 m away with a 90-degree change of heading; reports
 * the overshoot past the target along the line from the start. */
void check_waypoint(double x0, double y0, double z0, double h0, double tx, double ty, double tz, double th)
{
    Loop l;
    loop_init(&l, x0, y0, z0, h0);
    auv_control_target t;
    std::memset(&t, 0, sizeof t);
    t.mode = AUV_CONTROL_WAYPOINT;
    t.position[0] = tx;
    t.position[1] = ty;
    t.position[2] = tz;
    t.heading = th;
    auv_control_set_target(&l.ctl, &t);

    double ux = tx - x0, uy = ty - y0, len = std::hypot(ux, uy);
    ux /= len;
    uy /= len;
    double overshoot = 0, reached_at = -1;
    auv_control_output out;
    while (l.time < 60) {
        loop_step(&l, &out);
        const double *p = l.body.position;
        double along = (p[0] - tx) * ux + (p[1] - ty) * uy;
        overshoot = std::fmax(overshoot, along);
        double dist = std::sqrt(std::pow(p[0] - tx, 2) + std::pow(p[1] - ty, 2) + std::pow(p[2] - tz, 2));
        double herr = std::fabs(auv_dynamics_wrap_angle(l.body.heading - th));
        if (reached_at < 0 && dist < 0.2 && herr < 5 * M_PI / 180)
            reached_at = l.time;
    }
    const double *p = l.body.position;
    double dist = std::sqrt(std::pow(p[0] - tx, 2) + std::pow(p[1] - ty, 2) + std::pow(p[2] - tz, 2));
    double herr = deg(std::fabs(auv_dynamics_wrap_angle(l.body.heading - th)));
    print_message("  from (%g, %g, %g) h %g to (%g, %g, %g) h %g: reached at %.2f s, after 60 s %.3f m and "
                  "%.2f deg off, overshoot %.3f m\n",
                  x0, y0, z0, deg(h0), tx, ty, tz, deg(th), reached_at, dist, herr, overshoot);
    assert_true(reached_at > 0);
    assert_true(dist < 0.2);
    assert_true(herr < 5);
    assert_true(overshoot < 0.3);
}

void test_waypoint_diagonal(void **) { check_waypoint(0, 0, -1, 0, 3, 4, -1, M_PI / 2); }

void test_waypoint_straight_ahead_and_deeper(void **) { check_waypoint(0, 0, -0.5, 0, 5, 0, -1.5, M_PI / 2); }

void test_waypoint_behind(void **)
{
    /* Facing away from the target: it turns round to travel, then takes a
     * heading 90 degrees from the one it started with. */
    check_waypoint(1, 2, -1, M_PI, 6, 2, -1, -M_PI / 2);
}

void test_idle_is_no_thrust(void **)
{
    Loop l;
    loop_init(&l, 0, 0, -1, 0);
    l.body.nu[0] = 0.4;
    auv_control_output out;
    loop_step(&l, &out);
    for (double w : out.wrench)
        assert_true(w == 0);
}

void test_hold_depth_and_heading(void **)
{
    Loop l;
    loop_init(&l, 0, 0, -0.2, 0);
    l.body.nu[0] = 0.5; /* moving when the hold starts */
    auv_control_target t;
    std::memset(&t, 0, sizeof t);
    t.mode = AUV_CONTROL_HOLD;
    t.depth = 2;
    t.heading = -2.5;
    auv_control_set_target(&l.ctl, &t);
    auv_control_output out;
    while (l.time < 20)
        loop_step(&l, &out);
    assert_true(std::fabs(l.body.position[2] + 2) < 0.05);
    assert_true(std::fabs(auv_dynamics_wrap_angle(l.body.heading + 2.5)) < 2 * M_PI / 180);
    assert_true(std::fabs(l.body.nu[0]) < 0.02 && std::fabs(l.body.nu[1]) < 0.02);
}

void test_velocity_mode(void **)
{
    Loop l;
    loop_init(&l, 0, 0, -1, 0.3);
    auv_control_target t;
    std::memset(&t, 0, sizeof t);
    t.mode = AUV_CONTROL_VELOCITY;
    t.velocity[0] = 0.3;
    t.velocity[1] = -0.1;
    t.yaw_rate = 0.1;
    t.depth = 1;
    auv_control_set_target(&l.ctl, &t);
    auv_control_output out;
    while (l.time < 15)
        loop_step(&l, &out);
    assert_true(std::fabs(l.body.nu[0] - 0.3) < 0.02);
    assert_true(std::fabs(l.body.nu[1] + 0.1) < 0.02);
    /* Proportional tracking against a draggier vehicle than modelled leaves a small lag. */
    assert_true(std::fabs(l.body.nu[3] - 0.1) < 0.02);
    assert_true(std::fabs(l.body.position[2] + 1) < 0.05);
}

void test_surface_mode(void **)
{
    Loop l;
    loop_init(&l, 0, 0, -3, 1);
    l.body.nu[3] = 0.5;
    auv_control_target t;
    std::memset(&t, 0, sizeof t);
    t.mode = AUV_CONTROL_SURFACE;
    auv_control_set_target(&l.ctl, &t);
    auv_control_output out;
    while (l.time < 15)
        loop_step(&l, &out);
    assert_true(std::fabs(l.body.position[2]) < 0.05);
    assert_true(std::fabs(l.body.nu[3]) < 0.01);
}

/* The weighting of the description: a high kp_depth gives up forward speed
 * for depth when the thrusters saturate. */
void test_kp_depth_trades_speed_for_depth(void **)
{
    double surge_share[2];
    const double kp[2] = {1, 40};
    for (int k = 0; k < 2; k++) {
        Loop l;
        loop_init(&l, 0, 0, -0.5, 0);
        l.params.kp_depth = kp[k];
        auv_control_init(&l.ctl, &l.params);
        auv_control_target t;
        std::memset(&t, 0, sizeof t);
        t.mode = AUV_CONTROL_WAYPOINT;
        t.position[0] = 10;
        t.position[2] = -4;
        auv_control_set_target(&l.ctl, &t);
        auv_control_state s;
        observe(&l.body, &s);
        auv_control_output out;
        auv_control_update(&l.ctl, &s, &out);
        auv_thrust_cmd cmd;
        auv_thrusters_command(&l.thr, out.wrench, &cmd);
        double delivered[4];
        auv_thrusters_wrench(&l.thr, cmd.force, delivered);
        surge_share[k] = delivered[AUV_WRENCH_SURGE];
    }
    assert_true(surge_share[1] < 0.5 * surge_share[0]);
}

void test_bad_state_gives_finite_wrench(void **)
{
    auv_control_params p;
    auv_control_defaults(&p);
    auv_controller c;
    auv_control_init(&c, &p);
    auv_control_target t;
    std::memset(&t, 0, sizeof t);
    t.mode = AUV_CONTROL_WAYPOINT;
    t.position[0] = std::numeric_limits<double>::quiet_NaN();
    auv_control_set_target(&c, &t);
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    auv_control_state s = {{nan, 1, inf}, {inf, nan, -inf}, nan, inf, nan};
    for (int mode = -1; mode <= 5; mode++) {
        t.mode = mode;
        auv_control_set_target(&c, &t);
        auv_control_output out;
        auv_control_update(&c, &s, &out);
        for (double w : out.wrench)
            assert_true(std::isfinite(w));
    }
}

void test_parameters_checked(void **)
{
    auv_control_params p;
    auv_control_defaults(&p);
    char err[300];
    p.long_distance = 0.2;
    assert_int_equal(auv_control_check(&p, err, sizeof err), -1);
    assert_non_null(std::strstr(err, "long_distance"));
    auv_control_defaults(&p);
    p.kp_depth = -1;
    assert_int_equal(auv_control_check(&p, err, sizeof err), -1);
    assert_non_null(std::strstr(err, "kp_depth"));
}

/* In a current of 0.27 m/s, with a vehicle more buoyant than the controller's model: the
 * disturbance estimate leaves no standing error at the waypoint, the original law does. */
Standing hold_in_current(double ki_velocity, double ki_depth)
{
    Loop l;
    loop_init(&l, 0, 0, -1, 0);
    l.params.ki_velocity = ki_velocity;
    l.params.ki_depth = ki_depth;
    auv_control_init(&l.ctl, &l.params);
    l.body.current[0] = 0.25;
    l.body.current[1] = -0.1;
    auv_control_target t;
    std::memset(&t, 0, sizeof t);
    t.mode = AUV_CONTROL_WAYPOINT;
    t.position[0] = 3;
    t.position[2] = -1;
    t.heading = 0;
    auv_control_set_target(&l.ctl, &t);
    auv_control_output out;
    while (l.time < 120) loop_step(&l, &out);
    Standing r;
    r.horizontal = std::hypot(l.body.position[0] - 3, l.body.position[1]);
    r.depth = std::fabs(l.body.position[2] + 1);
    r.disturbance_x = out.disturbance[0];
    return r;
}

void test_disturbance_estimate_holds_against_current(void **)
{
    Standing plain = hold_in_current(0, 0), estimated = hold_in_current(1, 1);
    print_message("standing error in a 0.27 m/s current: %.3f m and %.3f m deep (original law), "
                  "%.4f m and %.4f m deep (estimate, %.3f m/s^2 east)\n",
                  plain.horizontal, plain.depth, estimated.horizontal, estimated.depth, estimated.disturbance_x);
    assert_true(plain.horizontal > 0.02 && plain.depth > 0.003);
    assert_true(estimated.horizontal < 0.005 && estimated.depth < 0.001);
    /* The water pushes east, and the model knows no current: the estimate asks for a push west. */
    assert_true(estimated.disturbance_x < 0);
    /* Surface mode clears it. */
    Loop l;
    loop_init(&l, 0, 0, -1, 0);
    l.params.ki_velocity = 1;
    auv_control_init(&l.ctl, &l.params);
    l.body.current[0] = 0.25;
    auv_control_target t;
    std::memset(&t, 0, sizeof t);
    t.mode = AUV_CONTROL_HOLD;
    t.depth = 1;
    auv_control_set_target(&l.ctl, &t);
    auv_control_output out;
    while (l.time < 20) loop_step(&l, &out);
    assert_true(std::fabs(out.disturbance[0]) > 0.01);
    t.mode = AUV_CONTROL_SURFACE;
    auv_control_set_target(&l.ctl, &t);
    loop_step(&l, &out);
    assert_true(out.disturbance[0] == 0 && l.ctl.disturbance[0] == 0);
}

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_waypoint_diagonal),
        cmocka_unit_test(test_waypoint_straight_ahead_and_deeper),
        cmocka_unit_test(test_waypoint_behind),
        cmocka_unit_test(test_idle_is_no_thrust),
        cmocka_unit_test(test_hold_depth_and_heading),
        cmocka_unit_test(test_velocity_mode),
        cmocka_unit_test(test_surface_mode),
        cmocka_unit_test(test_kp_depth_trades_speed_for_depth),
        cmocka_unit_test(test_bad_state_gives_finite_wrench),
        cmocka_unit_test(test_parameters_checked),
        cmocka_unit_test(test_disturbance_estimate_holds_against_current),
    };
    return cmocka_run_group_tests(tests, nullptr, nullptr);
}
