/* lib/command: HMAC-SHA256 over the command's fields, and the counter that refuses
 * replays, kept across restarts. The expected digests were computed apart from this
 * code, with Python's hmac over the layout in command.h (as the console signs). */
#include "command/command.h"
#include "log/log.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

static const char KEY[] = "0123456789abcdef0123456789abcdef";
static char g_dir[256], g_key[300], g_counter[300];

static int setup(void **state)
{
    (void)state;
    snprintf(g_dir, sizeof g_dir, "/tmp/auv-command-test-%d-XXXXXX", (int)getpid());
    if (!mkdtemp(g_dir)) return -1;
    setenv("AUV_RUN_DIR", g_dir, 1);
    snprintf(g_key, sizeof g_key, "%s/command.key", g_dir);
    snprintf(g_counter, sizeof g_counter, "%s/command.key.test.counter", g_dir);
    FILE *f = fopen(g_key, "w");
    if (!f) return -1;
    fprintf(f, "%s\n", KEY); /* the trailing newline is not part of the key */
    fclose(f);
    chmod(g_key, 0600);
    unlink(g_counter);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    return system(cmd) == 0 ? 0 : -1;
}

static void hex(const uint8_t *d, char *out)
{
    for (int i = 0; i < 32; i++) sprintf(out + 2 * i, "%02x", d[i]);
}

static auv_command_t make(const char *name, const char *arg, int64_t counter)
{
    auv_command_t c;
    memset(&c, 0, sizeof c);
    c.utime = 1234567890123;
    c.name = (char *)name;
    c.argument = (char *)arg;
    c.counter = counter;
    auv_command_sign((const uint8_t *)KEY, strlen(KEY), &c);
    return c;
}

static void test_digest_matches_an_independent_computation(void **state)
{
    (void)state;
    char h[65];
    auv_command_t c = make("abort", "", 42);
    hex(c.hmac, h);
    assert_string_equal(h, "6a06adb0aed0e1f7f52f0cb2e878c16ebb923b9471c791546070606641c5292b");
    c = make("cameras", "front off", 7);
    c.utime = -5;
    auv_command_sign((const uint8_t *)KEY, strlen(KEY), &c);
    hex(c.hmac, h);
    assert_string_equal(h, "071577fc22aceecde776279d88e2e8b8d16dee1325edfb642c04a3951f3ada35");
}

static void test_a_signed_command_is_accepted_once(void **state)
{
    (void)state;
    char why[320];
    auv_command_verifier *v = auv_command_verifier_new(g_key, NULL);
    auv_command_t c = make("abort", "", 5);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_OK);
    assert_int_equal(auv_command_last_counter(v), 5);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_REPLAYED);
    assert_non_null(strstr(why, "replayed"));
    auv_command_t older = make("start", "", 4);
    assert_int_equal(auv_command_verify(v, &older, why, sizeof why), AUV_COMMAND_REPLAYED);
    auv_command_t newer = make("start", "", 6);
    assert_int_equal(auv_command_verify(v, &newer, why, sizeof why), AUV_COMMAND_OK);
    auv_command_verifier_free(v);
}

static void test_every_altered_field_is_refused(void **state)
{
    (void)state;
    char why[320];
    auv_command_verifier *v = auv_command_verifier_new(g_key, NULL);
    auv_command_t c = make("cameras", "off", 10);
    auv_command_t a = c;
    a.name = (char *)"abort";
    assert_int_equal(auv_command_verify(v, &a, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    a = c;
    a.argument = (char *)"on";
    assert_int_equal(auv_command_verify(v, &a, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    a = c;
    a.counter = 11; /* a replay with a higher counter still needs the key */
    assert_int_equal(auv_command_verify(v, &a, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    a = c;
    a.utime++;
    assert_int_equal(auv_command_verify(v, &a, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    a = c;
    a.hmac[31] ^= 1;
    assert_int_equal(auv_command_verify(v, &a, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    /* Moving bytes between the name and the argument changes the message too. */
    auv_command_t b = make("camera", "soff", 12);
    memcpy(b.hmac, make("cameras", "off", 12).hmac, 32);
    assert_int_equal(auv_command_verify(v, &b, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    auv_command_t unsigned_cmd = c;
    memset(unsigned_cmd.hmac, 0, 32);
    assert_int_equal(auv_command_verify(v, &unsigned_cmd, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    /* Signed with another key. */
    auv_command_t other = c;
    auv_command_sign((const uint8_t *)"another key of thirty-two bytes!", 32, &other);
    assert_int_equal(auv_command_verify(v, &other, why, sizeof why), AUV_COMMAND_BAD_HMAC);
    assert_int_equal(auv_command_last_counter(v), 0);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_OK);
    a = c;
    a.name = NULL;
    assert_int_equal(auv_command_verify(v, &a, why, sizeof why), AUV_COMMAND_MALFORMED);
    auv_command_verifier_free(v);
}

static void test_the_counter_survives_a_restart(void **state)
{
    (void)state;
    char why[320];
    auv_command_verifier *v = auv_command_verifier_new(g_key, g_counter);
    auv_command_t c = make("abort", "", 1000);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_OK);
    auv_command_verifier_free(v);
    v = auv_command_verifier_new(g_key, g_counter);
    assert_int_equal(auv_command_last_counter(v), 1000);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_REPLAYED);
    auv_command_verifier_free(v);
}

static void test_without_a_usable_key_everything_is_refused(void **state)
{
    (void)state;
    char why[320], path[400];
    auv_command_t c = make("abort", "", 1);
    auv_command_verifier *v = auv_command_verifier_new(NULL, NULL);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_NO_KEY);
    auv_command_verifier_free(v);
    snprintf(path, sizeof path, "%s/missing.key", g_dir);
    v = auv_command_verifier_new(path, NULL);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_NO_KEY);
    assert_non_null(strstr(why, "missing.key"));
    /* The key appears later (the console made it): read at the next command. */
    FILE *f = fopen(path, "w");
    fputs(KEY, f);
    fclose(f);
    chmod(path, 0644);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_NO_KEY);
    assert_non_null(strstr(why, "chmod 600"));
    chmod(path, 0600);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_OK);
    auv_command_verifier_free(v);
    f = fopen(path, "w");
    fputs("short\n", f);
    fclose(f);
    v = auv_command_verifier_new(path, NULL);
    assert_int_equal(auv_command_verify(v, &c, why, sizeof why), AUV_COMMAND_NO_KEY);
    auv_command_verifier_free(v);
}

static void test_a_refusal_reaches_the_error_log(void **state)
{
    (void)state;
    char err[256];
    assert_int_equal(auv_log_open("test", err, sizeof err), 0);
    auv_command_verifier *v = auv_command_verifier_new(g_key, NULL);
    auv_command_t c = make("abort", "", 3);
    c.hmac[0] ^= 0x80;
    assert_false(auv_command_accept(v, &c));
    auv_command_verifier_free(v);
    auv_log_close();
    char path[400], line[1024];
    snprintf(path, sizeof path, "%s/errors.log", g_dir);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    bool found = false;
    while (fgets(line, sizeof line, f)) found |= strstr(line, "COMMAND") && strstr(line, "refused \"abort\"") &&
                                                 strstr(line, "HMAC");
    fclose(f);
    assert_true(found);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_digest_matches_an_independent_computation, setup, teardown),
        cmocka_unit_test_setup_teardown(test_a_signed_command_is_accepted_once, setup, teardown),
        cmocka_unit_test_setup_teardown(test_every_altered_field_is_refused, setup, teardown),
        cmocka_unit_test_setup_teardown(test_the_counter_survives_a_restart, setup, teardown),
        cmocka_unit_test_setup_teardown(test_without_a_usable_key_everything_is_refused, setup, teardown),
        cmocka_unit_test_setup_teardown(test_a_refusal_reaches_the_error_log, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
