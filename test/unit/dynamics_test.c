/* lib/dynamics: the rigid-body model against what physics says it must do. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "dynamics/dynamics.h"

#include <math.h>
#include <string.h>

static void start(auv_dynamics_params *p, auv_body_state *s, double z)
{
    auv_dynamics_defaults(p);
    char err[200];
    assert_int_equal(auv_dynamics_check(p, err, sizeof err), 0);
    memset(s, 0, sizeof *s);
    s->position[2] = z;
}

/* Terminal speed where a constant force equals linear plus quadratic drag:
 * l v + q v^2 = F. */
static double terminal(double l, double q, double f) { return (-l + sqrt(l * l + 4 * q * f)) / (2 * q); }

static void test_terminal_velocity_surge_and_heave(void **state)
{
    (void)state;
    auv_dynamics_params p;
    auv_body_state s;
    start(&p, &s, -2);
    const double surge[4] = {40, 0, 0, 0};
    auv_dynamics_advance(&p, &s, surge, 60);
    assert_true(fabs(s.nu[0] - terminal(p.linear_drag[0], p.quadratic_drag[0], 40)) < 1e-6);
    assert_true(fabs(s.nu[1]) < 1e-9 && fabs(s.nu[3]) < 1e-9);
    /* Heading 0: the world velocity is along +x. */
    double v[3];
    auv_dynamics_world_velocity(&s, v);
    assert_true(fabs(v[0] - s.nu[0]) < 1e-12 && fabs(v[1]) < 1e-12);

    start(&p, &s, -50);
    const double down[4] = {0, 0, -30, 0};
    auv_dynamics_advance(&p, &s, down, 30);
    /* Downward thrust against drag and the upward buoyancy. */
    assert_true(fabs(-s.nu[2] - terminal(p.linear_drag[2], p.quadratic_drag[2], 30 - p.buoyancy)) < 1e-6);
}

static void test_dead_thrusters_surface(void **state)
{
    (void)state;
    auv_dynamics_params p;
    auv_body_state s;
    start(&p, &s, -3);
    const double none[4] = {0, 0, 0, 0};
    double lowest_after = 0;
    for (int i = 0; i < 300; i++) { /* 150 s */
        auv_dynamics_advance(&p, &s, none, 0.5);
        if (i > 200)
            lowest_after = fmin(lowest_after, s.position[2]);
    }
    /* Up to the surface, and it stays there, floating inside the band. */
    assert_true(s.position[2] > 0 && s.position[2] < p.surface_band);
    assert_true(lowest_after > -0.01);
    assert_true(fabs(s.nu[2]) < 1e-3);
}

static void test_turn_in_a_circle(void **state)
{
    (void)state;
    auv_dynamics_params p;
    auv_body_state s;
    start(&p, &s, -1);
    const double w[4] = {20, 0, 0, 1.0};
    auv_dynamics_advance(&p, &s, w, 120);
    /* Steady yaw rate and a closed circle: speed and yaw rate constant, so after
     * one more period the vehicle is back where it was. */
    double r = s.nu[3];
    assert_true(r > 0);
    double period = 2 * M_PI / r, x = s.position[0], y = s.position[1], h = s.heading;
    auv_dynamics_advance(&p, &s, w, period);
    assert_true(fabs(s.position[0] - x) < 1e-3 && fabs(s.position[1] - y) < 1e-3);
    assert_true(fabs(auv_dynamics_wrap_angle(s.heading - h)) < 1e-3);
}

static void test_wrench_for_inverts_accel(void **state)
{
    (void)state;
    auv_dynamics_params p;
    auv_body_state s;
    start(&p, &s, -1);
    const double nus[3][4] = {{0.5, -0.2, 0.1, 0.3}, {-0.3, 0.4, -0.2, -0.6}, {0, 0, 0, 0}};
    const double want[4] = {0.7, -0.1, 0.25, -0.4};
    for (int k = 0; k < 3; k++) {
        memcpy(s.nu, nus[k], sizeof s.nu);
        double w[4], a[4];
        auv_dynamics_wrench_for(&p, &s, want, w);
        auv_dynamics_accel(&p, &s, w, a);
        for (int i = 0; i < 4; i++)
            assert_true(fabs(a[i] - want[i]) < 1e-12);
    }
}

static void test_fixed_step_converges(void **state)
{
    (void)state;
    /* Fourth order: halving the step changes a 10 s run by far less than a millimetre. */
    auv_dynamics_params p;
    auv_body_state a, b;
    start(&p, &a, -1);
    b = a;
    const double w[4] = {30, 10, -5, 2};
    auv_dynamics_advance(&p, &a, w, 10);
    p.step /= 2;
    auv_dynamics_advance(&p, &b, w, 10);
    for (int i = 0; i < 3; i++)
        assert_true(fabs(a.position[i] - b.position[i]) < 1e-6);
}

static void test_bad_input(void **state)
{
    (void)state;
    auv_dynamics_params p;
    auv_body_state s;
    start(&p, &s, -1);
    const double w[4] = {NAN, INFINITY, 0, -INFINITY};
    auv_dynamics_advance(&p, &s, w, 1);
    for (int i = 0; i < 3; i++)
        assert_true(isfinite(s.position[i]));
    assert_true(auv_dynamics_wrap_angle(NAN) == 0);
    assert_true(fabs(auv_dynamics_wrap_angle(3 * M_PI) - M_PI) < 1e-12);
    assert_true(fabs(auv_dynamics_wrap_angle(-M_PI) - M_PI) < 1e-12);

    char err[200];
    p.mass = -1;
    assert_int_equal(auv_dynamics_check(&p, err, sizeof err), -1);
    assert_non_null(strstr(err, "mass"));
    auv_dynamics_defaults(&p);
    p.step = 0;
    assert_int_equal(auv_dynamics_check(&p, err, sizeof err), -1);
    assert_non_null(strstr(err, "step"));
}

/* In a current, an unpowered vehicle is carried along at the water's speed (drag acts on
 * the velocity through the water), whatever its heading; still water leaves it at rest. */
static void test_current_carries_the_vehicle(void **state)
{
    (void)state;
    auv_dynamics_params p;
    auv_body_state s;
    start(&p, &s, -2);
    p.buoyancy = 0; /* neutral: nothing vertical */
    s.heading = 0.7;
    s.current[0] = 0.2;
    s.current[1] = -0.1;
    const double none[4] = {0, 0, 0, 0};
    auv_dynamics_advance(&p, &s, none, 120);
    double v[3];
    auv_dynamics_world_velocity(&s, v);
    assert_true(fabs(v[0] - 0.2) < 1e-3 && fabs(v[1] + 0.1) < 1e-3 && fabs(v[2]) < 1e-9);
    assert_true(s.current[0] == 0.2 && s.current[1] == -0.1); /* the step keeps the water */
    start(&p, &s, -2);
    p.buoyancy = 0;
    auv_dynamics_advance(&p, &s, none, 10);
    assert_true(fabs(s.nu[0]) < 1e-12 && fabs(s.nu[1]) < 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_terminal_velocity_surge_and_heave),
        cmocka_unit_test(test_current_carries_the_vehicle),
        cmocka_unit_test(test_dead_thrusters_surface),
        cmocka_unit_test(test_turn_in_a_circle),
        cmocka_unit_test(test_wrench_for_inverts_accel),
        cmocka_unit_test(test_fixed_step_converges),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
