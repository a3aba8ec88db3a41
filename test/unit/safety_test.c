/* lib/safety: the inputs' decoder and its inverse, the `safety` section, and the arming
 * state machine's transitions (docs/running.md, "Arming"). */
#include "config/config.h"
#include "safety/safety.h"

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#define S 1000000 /* a second of clock time */

static auv_dac_in_t reading(int digital_in, double battery_input_volts, double *volts)
{
    for (int i = 0; i < 16; i++) volts[i] = 0;
    volts[14] = battery_input_volts;
    auv_dac_in_t in = {.utime = 1, .n = 16, .volts = volts, .connected = true, .digital_in = (int16_t)digital_in};
    return in;
}

static void decoder_reads_the_levels_of_the_section(void **state)
{
    (void)state;
    auv_safety_config c;
    auv_safety_defaults(&c);
    double v[16];
    auv_safety_inputs s;
    /* DI0 = 1 (kill plug in), DI1 = 1 (mission on), DI2 = 0 (dry); 4 V through 4:1. */
    auv_dac_in_t in = reading(0x3, 4.0, v);
    auv_safety_decode(&c, &in, &s);
    assert_true(s.known);
    assert_false(s.kill_pulled);
    assert_true(s.mission_on);
    assert_false(s.leak);
    assert_true(fabs(s.battery_voltage - 16.0) < 1e-9);
    /* All zero: the kill reads pulled (a broken wire kills), the switch off, dry. */
    in = reading(0, 4.0, v);
    auv_safety_decode(&c, &in, &s);
    assert_true(s.kill_pulled);
    assert_false(s.mission_on);
    assert_false(s.leak);
    in = reading(0x5, 4.0, v);
    auv_safety_decode(&c, &in, &s);
    assert_true(s.leak);
    /* Other inputs and levels. */
    c.kill_input = 5;
    c.kill_level = 1;
    c.leak_input = 7;
    c.leak_level = 0;
    in = reading(1 << 5, 4.0, v);
    auv_safety_decode(&c, &in, &s);
    assert_true(s.kill_pulled);
    assert_true(s.leak); /* DI7 reads 0, which is wet at leak_level 0 */
    /* Not connected: nothing is known, nothing reads as pulled or wet. */
    in.connected = false;
    auv_safety_decode(&c, &in, &s);
    assert_false(s.known);
    assert_false(s.kill_pulled);
    assert_true(isnan(s.battery_voltage));
    /* A battery channel the reading does not have is unknown. */
    auv_safety_defaults(&c);
    in = reading(0x1, 4.0, v);
    in.n = 10;
    auv_safety_decode(&c, &in, &s);
    assert_true(isnan(s.battery_voltage));
}

static void encoder_is_the_decoders_inverse(void **state)
{
    (void)state;
    auv_safety_config c;
    auv_safety_defaults(&c);
    double v[16];
    for (int levels = 0; levels < 8; levels++) {
        c.kill_level = levels & 1;
        c.mission_level = (levels >> 1) & 1;
        c.leak_level = (levels >> 2) & 1;
        for (int k = 0; k < 8; k++) {
            bool kill = k & 1, mission = k & 2, leak = k & 4;
            auv_dac_in_t in = reading(auv_safety_encode(&c, kill, mission, leak),
                                      auv_safety_battery_input_volts(&c, 15.2), v);
            auv_safety_inputs s;
            auv_safety_decode(&c, &in, &s);
            assert_int_equal(s.kill_pulled, kill);
            assert_int_equal(s.mission_on, mission);
            assert_int_equal(s.leak, leak);
            assert_true(fabs(s.battery_voltage - 15.2) < 1e-9);
        }
    }
}

static void section_is_read_and_checked(void **state)
{
    (void)state;
    char err[300];
    auv_safety_config c;
    auv_config *cfg = auv_config_load_string("t.conf", "safety { kill_input = 4; kill_level = 1; countdown = 2; "
                                             "restart_on_rearm = \"yes\"; battery_channel = 3; }", NULL, 0, err, sizeof err);
    assert_non_null(cfg);
    assert_int_equal(auv_safety_load(&c, cfg, 8, 16, err, sizeof err), 0);
    assert_int_equal(c.kill_input, 4);
    assert_int_equal(c.kill_level, 1);
    assert_int_equal(c.battery_channel, 3);
    assert_true(c.restart_on_rearm);
    assert_true(fabs(c.countdown - 2) < 1e-12);
    auv_config_free(cfg);
    const char *bad[] = {
        "safety { kill_input = 8; }",          /* beyond the module's 8 discrete inputs */
        "safety { leak_input = 0; }",          /* the kill switch's input */
        "safety { kill_level = 2; }",
        "safety { battery_surface = 15; }",    /* above battery_warn */
        "safety { battery_channel = 16; }",
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        cfg = auv_config_load_string("t.conf", bad[i], NULL, 0, err, sizeof err);
        assert_non_null(cfg);
        err[0] = 0;
        assert_int_equal(auv_safety_load(&c, cfg, 8, 16, err, sizeof err), -1);
        assert_non_null(strstr(err, "safety."));
        auv_config_free(cfg);
    }
}

static auv_safety_inputs inputs(bool kill, bool mission, bool leak, double battery)
{
    return (auv_safety_inputs){.known = true, .kill_pulled = kill, .mission_on = mission, .leak = leak,
                               .battery_voltage = battery};
}

/* Updates until nothing changes; the state reached. */
static int settle(auv_arming *a, auv_safety_inputs in, int64_t now)
{
    for (int i = 0; i < 8 && (auv_arming_update(a, &in, now) & AUV_ARMING_CHANGED); i++) {}
    return a->state;
}

static void arms_counts_down_and_runs(void **state)
{
    (void)state;
    auv_safety_config c;
    auv_safety_defaults(&c);
    auv_arming a;
    auv_arming_init(&a, &c, 0);
    assert_int_equal(a.state, AUV_ARMING_DISARMED);
    /* Nothing arms on an unknown input. */
    auv_safety_inputs none = {.known = false, .battery_voltage = NAN};
    assert_int_equal(auv_arming_update(&a, &none, 1 * S), 0);
    assert_int_equal(a.state, AUV_ARMING_DISARMED);
    assert_int_equal(settle(&a, inputs(true, true, false, 16), 1 * S), AUV_ARMING_DISARMED);
    assert_string_equal(a.reason, "kill switch pulled");
    assert_int_equal(settle(&a, inputs(false, false, false, 16), 2 * S), AUV_ARMING_ARMED);
    assert_int_equal(a.since, 2 * S);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 3 * S), AUV_ARMING_COUNTDOWN);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 3 * S + 4999999), AUV_ARMING_COUNTDOWN);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 8 * S), AUV_ARMING_RUNNING);
    /* The mission switch going off while running does not stop it. */
    assert_int_equal(settle(&a, inputs(false, false, false, 16), 9 * S), AUV_ARMING_RUNNING);
    assert_int_equal(auv_arming_mission_ended(&a, 0, "complete", 10 * S), AUV_ARMING_CHANGED);
    assert_int_equal(a.state, AUV_ARMING_ENDED);
    assert_string_equal(a.reason, "mission complete");
    /* Ended is the end: the switches do nothing more. */
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 11 * S), AUV_ARMING_ENDED);
}

static void countdown_off_goes_back_and_zero_countdown_runs_at_once(void **state)
{
    (void)state;
    auv_safety_config c;
    auv_safety_defaults(&c);
    auv_arming a;
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_COUNTDOWN);
    assert_int_equal(settle(&a, inputs(false, false, false, 16), 2 * S), AUV_ARMING_ARMED);
    assert_string_equal(a.reason, "mission switch off during the countdown");
    c.countdown = 0;
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_RUNNING);
    assert_int_equal(a.transitions, 3); /* armed, countdown, running: each its own transition */
}

static void kill_ends_or_restarts(void **state)
{
    (void)state;
    auv_safety_config c;
    auv_safety_defaults(&c);
    c.countdown = 0;
    auv_arming a;
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_RUNNING);
    assert_int_equal(settle(&a, inputs(true, true, false, 16), 2 * S), AUV_ARMING_KILLED);
    assert_false(auv_arming_may_drive(a.state));
    /* Without restart_on_rearm, putting the plug back in does not run again. */
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 3 * S), AUV_ARMING_KILLED);
    c.restart_on_rearm = true;
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_RUNNING);
    assert_int_equal(settle(&a, inputs(true, true, false, 16), 2 * S), AUV_ARMING_KILLED);
    assert_int_equal(settle(&a, inputs(true, true, false, 16), 3 * S), AUV_ARMING_KILLED);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 4 * S), AUV_ARMING_RUNNING);
    /* A kill during the countdown is a kill too. */
    c.countdown = 5;
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_COUNTDOWN);
    assert_int_equal(settle(&a, inputs(true, true, false, 16), 2 * S), AUV_ARMING_KILLED);
}

static void leak_battery_and_operator_abort(void **state)
{
    (void)state;
    auv_safety_config c;
    auv_safety_defaults(&c);
    c.countdown = 0;
    c.restart_on_rearm = true;
    auv_arming a;
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_RUNNING);
    assert_int_equal(settle(&a, inputs(false, true, true, 16), 2 * S), AUV_ARMING_ABORTED);
    assert_string_equal(a.reason, "leak: surfacing");
    assert_true(auv_arming_may_drive(a.state));
    /* A kill during the abort kills, and re-arming does not undo what made the abort. */
    assert_int_equal(settle(&a, inputs(true, true, true, 16), 3 * S), AUV_ARMING_KILLED);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 4 * S), AUV_ARMING_KILLED);

    /* Battery: the warning once, after battery_hold; the abort below the surfacing level. */
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_RUNNING);
    assert_int_equal(auv_arming_update(&a, &(auv_safety_inputs){true, false, true, false, 14.0}, 2 * S), 0);
    assert_int_equal(auv_arming_update(&a, &(auv_safety_inputs){true, false, true, false, 14.0}, 3 * S),
                     AUV_ARMING_NOTE);
    assert_non_null(strstr(a.note, "battery 14.00 V below the warning level 14.40 V"));
    assert_int_equal(auv_arming_update(&a, &(auv_safety_inputs){true, false, true, false, 13.9}, 4 * S), 0);
    /* A sag shorter than battery_hold passes. */
    assert_int_equal(auv_arming_update(&a, &(auv_safety_inputs){true, false, true, false, 13.0}, 5 * S), 0);
    assert_int_equal(auv_arming_update(&a, &(auv_safety_inputs){true, false, true, false, 14.0}, 5 * S + 500000), 0);
    assert_int_equal(a.state, AUV_ARMING_RUNNING);
    assert_int_equal(auv_arming_update(&a, &(auv_safety_inputs){true, false, true, false, 13.5}, 6 * S), 0);
    assert_int_equal(auv_arming_update(&a, &(auv_safety_inputs){true, false, true, false, 13.4}, 7 * S),
                     AUV_ARMING_CHANGED);
    assert_int_equal(a.state, AUV_ARMING_ABORTED);
    assert_non_null(strstr(a.reason, "below the surfacing level 13.60 V"));
    /* An aborted mission's end keeps it aborted; an abort then is nothing. */
    assert_int_equal(auv_arming_mission_ended(&a, 3, "at the surface", 8 * S), 0);
    assert_int_equal(auv_arming_abort(&a, "aborted by the operator", 8 * S), 0);
    assert_int_equal(a.state, AUV_ARMING_ABORTED);

    /* The operator's abort from running; none while disarmed. */
    auv_arming_init(&a, &c, 0);
    assert_int_equal(auv_arming_abort(&a, "aborted by the operator", 1 * S), 0);
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 1 * S), AUV_ARMING_RUNNING);
    assert_int_equal(auv_arming_abort(&a, "aborted by the operator", 2 * S), AUV_ARMING_CHANGED);
    assert_string_equal(a.reason, "aborted by the operator: surfacing");
    /* A leak or a flat battery keeps the vehicle from arming. */
    auv_arming_init(&a, &c, 0);
    assert_int_equal(settle(&a, inputs(false, false, true, 16), 1 * S), AUV_ARMING_DISARMED);
    assert_non_null(strstr(a.reason, "leak"));
    /* Unknown inputs hold the state. */
    assert_int_equal(settle(&a, inputs(false, true, false, 16), 2 * S), AUV_ARMING_RUNNING);
    auv_safety_inputs none = {.known = false, .battery_voltage = NAN};
    assert_int_equal(settle(&a, none, 3 * S), AUV_ARMING_RUNNING);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(decoder_reads_the_levels_of_the_section),
        cmocka_unit_test(encoder_is_the_decoders_inverse),
        cmocka_unit_test(section_is_read_and_checked),
        cmocka_unit_test(arms_counts_down_and_runs),
        cmocka_unit_test(countdown_off_goes_back_and_zero_countdown_runs_at_once),
        cmocka_unit_test(kill_ends_or_restarts),
        cmocka_unit_test(leak_battery_and_operator_abort),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
