/* The clock's real, warped and replay modes. */
#include "clock/clock.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

static void set_env(const char *warp, int64_t epoch, const char *mode)
{
    char buf[32];
    if (warp) setenv("AUV_WARP", warp, 1); else unsetenv("AUV_WARP");
    if (epoch) { snprintf(buf, sizeof buf, "%lld", (long long)epoch); setenv("AUV_EPOCH_US", buf, 1); }
    else unsetenv("AUV_EPOCH_US");
    if (mode) setenv("AUV_CLOCK", mode, 1); else unsetenv("AUV_CLOCK");
}

static void real_time_follows_wall_clock(void **state)
{
    (void)state;
    char err[128];
    set_env(NULL, 0, NULL);
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), 0);
    assert_false(auv_clock_replay());
    int64_t d = auv_clock_now() - auv_clock_wall_us();
    assert_true(d > -1000 && d < 1000);
    assert_true(auv_clock_warp() == 1.0);
}

static void warp_runs_faster_around_the_shared_epoch(void **state)
{
    (void)state;
    char err[128];
    int64_t epoch = auv_clock_wall_us() - 1000000; /* the run began a second ago */
    set_env("20", epoch, NULL);
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), 0);
    assert_int_equal(auv_clock_epoch_us(), epoch);
    /* One real second at warp 20 is twenty seconds of clock time. */
    double e = auv_clock_elapsed();
    assert_true(e > 19.5 && e < 21.0);
    int64_t a = auv_clock_now();
    auv_clock_sleep(1000000); /* one clock second: 50 ms of real time */
    int64_t b = auv_clock_now();
    assert_true(b - a >= 1000000);
    assert_true(b - a < 3000000);
    assert_int_equal(auv_clock_real_us(2000000), 100000);
    /* A wall time (a kernel's receive stamp) in clock time: the epoch is the epoch, and a
     * wall millisecond is twenty clock milliseconds. */
    assert_true(auv_clock_at_wall(epoch) == epoch);
    assert_true(auv_clock_at_wall(epoch + 1000) - auv_clock_at_wall(epoch) == 20000);
}

static void two_processes_with_one_epoch_agree(void **state)
{
    (void)state;
    /* Agreement comes from the formula, not from shared memory: the same epoch and
     * warp give the same "now" at the same wall time, whoever computes it. */
    char err[128];
    int64_t epoch = auv_clock_wall_us() - 5000000;
    set_env("4", epoch, NULL);
    auv_clock_init_from_env(err, sizeof err);
    int64_t wall = auv_clock_wall_us();
    int64_t mine = auv_clock_now();
    int64_t expected = epoch + (wall - epoch) * 4;
    assert_true(llabs(mine - expected) < 20000);
}

static void set_warp_keeps_time_continuous(void **state)
{
    (void)state;
    char err[128];
    set_env("1", 0, NULL);
    auv_clock_init_from_env(err, sizeof err);
    int64_t before = auv_clock_now();
    assert_int_equal(auv_clock_set_warp(10), 0);
    int64_t after = auv_clock_now();
    assert_true(after >= before && after - before < 10000);
    assert_int_equal(auv_clock_set_warp(0), -1);
    assert_int_equal(auv_clock_set_warp(-3), -1);
    assert_true(auv_clock_warp() == 10.0);
}

static void replay_takes_time_from_messages(void **state)
{
    (void)state;
    char err[128];
    set_env(NULL, 0, "replay");
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), 0);
    assert_true(auv_clock_replay());
    assert_int_equal(auv_clock_now(), 0);
    auv_clock_observe(1000);
    assert_int_equal(auv_clock_now(), 1000);
    auv_clock_observe(500); /* never backwards */
    assert_int_equal(auv_clock_now(), 1000);
    auv_clock_observe(1765700000000000LL);
    assert_int_equal(auv_clock_now(), 1765700000000000LL);
    assert_int_equal(auv_clock_real_us(1000000), 0);
    int64_t t0 = auv_clock_mono_us();
    auv_clock_sleep(5000000); /* returns at once in replay */
    assert_true(auv_clock_mono_us() - t0 < 100000);
    auv_clock_set_replay(false);
    assert_false(auv_clock_replay());
}

/* A dispatch's instant: held, now() is that instant on this thread only, until released. */
static void *read_now(void *out)
{
    *(int64_t *)out = auv_clock_now();
    return NULL;
}

static void a_held_instant_is_this_threads_now(void **state)
{
    (void)state;
    char err[128];
    set_env(NULL, 0, NULL);
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), 0);
    int64_t t = auv_clock_now() - 5000000;
    auv_clock_hold(t);
    auv_clock_sleep(2000);
    assert_int_equal(auv_clock_now(), t);
    int64_t other = 0;
    pthread_t th;
    pthread_create(&th, NULL, read_now, &other);
    pthread_join(th, NULL);
    assert_true(other > t + 4000000); /* another thread keeps the real clock */
    auv_clock_release();
    assert_true(auv_clock_now() > t + 4000000);
}

static void malformed_environment_is_reported(void **state)
{
    (void)state;
    char err[128];
    set_env("fast", 0, NULL);
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), -1);
    assert_non_null(strstr(err, "AUV_WARP=fast"));
    assert_true(auv_clock_warp() == 1.0);
    set_env("-2", 0, NULL);
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), -1);
    set_env(NULL, 0, "sideways");
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), -1);
    assert_non_null(strstr(err, "AUV_CLOCK=sideways"));
    set_env(NULL, 0, NULL);
    setenv("AUV_EPOCH_US", "12abc", 1);
    assert_int_equal(auv_clock_init_from_env(err, sizeof err), -1);
    unsetenv("AUV_EPOCH_US");
}

/* Times from messages may be anything: differences saturate, and a stamp from
 * the future keeps a message fresh no longer than max_age after it came. */
static void differences_of_message_times_saturate(void **state)
{
    (void)state;
    assert_true(auv_clock_since(1000, 400) == 600);
    assert_true(auv_clock_since(400, 1000) == -600);
    assert_true(auv_clock_since(INT64_MAX, -5) == INT64_MAX);
    assert_true(auv_clock_since(1797240089526238LL, INT64_MIN + 7) == INT64_MAX);
    assert_true(auv_clock_since(-10, INT64_MAX) == INT64_MIN);
    int64_t now = 5000000;
    assert_true(auv_clock_fresh(now, now - 100, now - 50, 500));
    assert_false(auv_clock_fresh(now, now - 600, now - 50, 500));      /* stamped too long ago */
    assert_true(auv_clock_fresh(now, now + 3600000000LL, now - 400, 500)); /* future stamp, just came */
    assert_false(auv_clock_fresh(now, now + 3600000000LL, now - 600, 500)); /* ... but not for ever */
    assert_false(auv_clock_fresh(now, INT64_MIN, now, 500));
}

/* Ensembles 125 ms apart on the instrument's clock, which is an hour off ours. */
static void device_clock_keeps_the_devices_spacing(void **state)
{
    (void)state;
    const int64_t hour = 3600000000LL, step = 125000, max_step = 1000000, drift = 1000000;
    auv_device_clock c = {0};
    int64_t t0 = 50000000;
    /* The first is taken at its arrival; read late in one batch, the next three keep 125 ms apart. */
    assert_true(auv_device_clock_map(&c, hour, t0, max_step, drift) == t0);
    int64_t late = t0 + 4 * step + 2000;
    int64_t m1 = auv_device_clock_map(&c, hour + step, late, max_step, drift);
    int64_t m2 = auv_device_clock_map(&c, hour + 2 * step, late + 40, max_step, drift);
    int64_t m3 = auv_device_clock_map(&c, hour + 3 * step, late + 80, max_step, drift);
    assert_true(m1 - t0 >= step && m1 - t0 <= step + step / 100);
    assert_true(m2 - m1 >= step && m2 - m1 <= step + step / 100);
    assert_true(m3 - m2 >= step && m3 - m2 <= step + step / 100);
    /* A device clock 0.5% slow is followed (the slew is up to 1% a step), each step within 1%. */
    int64_t dev = hour + 3 * step, arr = late + 80, m = m3;
    for (int k = 0; k < 2000; k++) {
        dev += step;
        arr += step + step / 200;
        int64_t next = auv_device_clock_map(&c, dev, arr, max_step, drift);
        assert_true(next - m >= step - step / 100 && next - m <= step + step / 100);
        m = next;
    }
    assert_true(llabs(arr - m) < step / 100);
    /* A clock that stands still, goes back, or jumps: taken up afresh at the arrival. */
    arr += step;
    assert_true(auv_device_clock_map(&c, dev, arr, max_step, drift) == arr);
    arr += step;
    assert_true(auv_device_clock_map(&c, dev - hour, arr, max_step, drift) == arr);
    arr += step;
    assert_true(auv_device_clock_map(&c, dev + 2 * max_step, arr, max_step, drift) == arr);
    /* A backlog older than max_drift: the arrival again, not a time seconds ago. */
    int64_t d0 = dev + 2 * max_step;
    for (int k = 1; k <= 20; k++)
        m = auv_device_clock_map(&c, d0 + k * 100000, arr + 100, max_step, drift);
    assert_true(llabs(m - (arr + 100)) <= drift);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(real_time_follows_wall_clock),
        cmocka_unit_test(warp_runs_faster_around_the_shared_epoch),
        cmocka_unit_test(two_processes_with_one_epoch_agree),
        cmocka_unit_test(set_warp_keeps_time_continuous),
        cmocka_unit_test(replay_takes_time_from_messages),
        cmocka_unit_test(a_held_instant_is_this_threads_now),
        cmocka_unit_test(malformed_environment_is_reported),
        cmocka_unit_test(differences_of_message_times_saturate),
        cmocka_unit_test(device_clock_keeps_the_devices_spacing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
