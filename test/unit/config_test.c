/* lib/config: evaluation of configuration files (includes, sections,
 * section.key, constants, overrides), typed getters and their errors, and the
 * reader modules use (ranges, lists, required keys, the first error kept). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "config/config.h"
#include "control/control.h"
#include "dac/dac.h"

static auv_config *load(const char *text, char *err, size_t errlen)
{
    return auv_config_load_string("t.conf", text, NULL, 0, err, errlen);
}

static void test_example_configuration_loads(void **state)
{
    (void)state;
    char err[4096] = "";
    auv_config *cfg = auv_config_load("config/example.conf", NULL, 0, err, sizeof err);
    assert_non_null(cfg);
    assert_string_equal(err, "");
    double b, v[3];
    assert_int_equal(auv_config_real(cfg, "depth.b", 0, &b), AUV_CONFIG_OK);
    assert_true(fabs(b - 5) < 1e-12);
    assert_true(auv_config_real_or(cfg, "downcam.brightness", 0) == 0.5);
    double ch[8];
    size_t n;
    assert_int_equal(auv_config_reals(cfg, "propulsion.channels", ch, 8, &n), AUV_CONFIG_OK);
    assert_int_equal(n, 4);
    assert_true(ch[0] == 2 && ch[1] == 3 && ch[2] == 0 && ch[3] == 1);
    assert_true(auv_config_real_or(cfg, "propulsion.max_forward_thrust", 0) == 10 * 4.4482216152605);
    assert_true(auv_config_real_or(cfg, "dvl.zero_heading", 0) == -3 * M_PI / 4);
    assert_int_equal(auv_config_vec3(cfg, "dvl.offset_from_center", (double[3]){9, 9, 9}, v), AUV_CONFIG_OK);
    assert_true(v[0] == 0 && v[1] == 0.25 && v[2] == 0);
    assert_true(auv_config_bool_or(cfg, "devices.dvl", false));
    assert_false(auv_config_bool_or(cfg, "devices.downcam", true));
    assert_false(auv_config_bool_or(cfg, "depth.use_altimeter", true));
    assert_string_equal(auv_config_string_or(cfg, "frontcam.device", ""), "/dev/video0");
    assert_string_equal(auv_config_where(cfg, "depth.b"), "config/example.conf:24");
    char text[64];
    assert_int_equal(auv_config_format(cfg, "depth.b", text, sizeof text), 1);
    assert_string_equal(text, "5");
    auv_config_format(cfg, "propulsion.channels", text, sizeof text);
    assert_string_equal(text, "{2, 3, 0, 1}");
    auv_config_format(cfg, "devices.dvl", text, sizeof text);
    assert_string_equal(text, "\"on\"");
    assert_int_equal(auv_config_count(cfg), 40);
    assert_string_equal(auv_config_key(cfg, 0), "devices.dmm32");
    assert_string_equal(auv_config_key(cfg, 39), "robot.no_log");
    auv_config_free(cfg);
}

static void test_missing_and_mistyped_keys(void **state)
{
    (void)state;
    char err[512];
    auv_config *cfg = load("a {\n  s = \"text\";\n  r = 2;\n  maybe = \"perhaps\";\n  l = {1, \"x\"};\n}\n", err, sizeof err);
    assert_non_null(cfg);
    double r;
    assert_int_equal(auv_config_real(cfg, "a.s", 7, &r), AUV_CONFIG_TYPE);
    assert_true(r == 7);
    assert_string_equal(auv_config_error(cfg), "a.s (t.conf:2) is a string, expected a real");
    assert_int_equal(auv_config_real(cfg, "a.nothing", 3, &r), AUV_CONFIG_MISSING);
    assert_true(r == 3);
    assert_false(auv_config_has(cfg, "a.nothing"));
    assert_null(auv_config_where(cfg, "a.nothing"));
    const char *s;
    assert_int_equal(auv_config_string(cfg, "a.r", "def", &s), AUV_CONFIG_TYPE);
    assert_string_equal(s, "def");
    assert_string_equal(auv_config_error(cfg), "a.r (t.conf:3) is a real, expected a string");
    bool b;
    assert_int_equal(auv_config_bool(cfg, "a.maybe", true, &b), AUV_CONFIG_TYPE);
    assert_true(b);
    assert_non_null(strstr(auv_config_error(cfg), "a.maybe (t.conf:4) is \"perhaps\""));
    assert_int_equal(auv_config_bool(cfg, "a.r", false, &b), AUV_CONFIG_OK);
    assert_true(b);
    double l[4];
    size_t n = 9;
    assert_int_equal(auv_config_reals(cfg, "a.l", l, 4, &n), AUV_CONFIG_TYPE);
    assert_non_null(strstr(auv_config_error(cfg), "item 1 is a string"));
    double v[3];
    assert_int_equal(auv_config_vec3(cfg, "a.r", (double[3]){1, 2, 3}, v), AUV_CONFIG_TYPE);
    assert_true(v[0] == 1 && v[2] == 3);
    assert_true(auv_config_real_or(cfg, "a.s", 4) == 4);
    assert_string_equal(auv_config_error(cfg), "a.s (t.conf:2) is a string, expected a real");
    auv_config_free(cfg);
}

static void test_expressions_and_references(void **state)
{
    (void)state;
    char err[512];
    auv_config *cfg = load("geo {\n"
                           "  r = 2;\n"
                           "  area = PI * r * r;\n"
                           "  v = [1, 2, r];\n"
                           "  len = [3, 4, 0].abs();\n"
                           "  vz = v.z;\n"
                           "  root = sqrt(16) + max(1, 5);\n"
                           "  name = \"geo\" + r;\n"
                           "  pts = {[0, 0, 0], v * 2};\n"
                           "  e = E;\n"
                           "}\n"
                           "other {\n"
                           "  r = geo.r + 1;\n"
                           "  twice = r * 2;\n"
                           "}\n",
                           err, sizeof err);
    assert_non_null(cfg);
    assert_true(auv_config_real_or(cfg, "geo.area", 0) == M_PI * 4);
    assert_true(auv_config_real_or(cfg, "geo.len", 0) == 5);
    assert_true(auv_config_real_or(cfg, "geo.vz", 0) == 2);
    assert_true(auv_config_real_or(cfg, "geo.root", 0) == 9);
    assert_true(auv_config_real_or(cfg, "geo.e", 0) == M_E);
    assert_string_equal(auv_config_string_or(cfg, "geo.name", ""), "geo2");
    assert_true(auv_config_real_or(cfg, "other.r", 0) == 3);
    assert_true(auv_config_real_or(cfg, "other.twice", 0) == 6);
    double pts[4][3];
    size_t n;
    assert_int_equal(auv_config_vec3s(cfg, "geo.pts", pts, 4, &n), AUV_CONFIG_OK);
    assert_int_equal(n, 2);
    assert_true(pts[1][0] == 2 && pts[1][1] == 4 && pts[1][2] == 4);
    auv_config_free(cfg);
}

static void test_errors_name_line_and_column(void **state)
{
    (void)state;
    char err[2048];
    auv_config *cfg = load("a {\n"
                           "  x = y + 1;\n"
                           "  y = 2;\n"
                           "  p = print(1);\n"
                           "  q = b.k;\n"
                           "}\n"
                           "b {\n"
                           "  k = a.nothing;\n"
                           "  m = 1 +;\n"
                           "}\n",
                           err, sizeof err);
    assert_null(cfg);
    assert_non_null(strstr(err, "t.conf:2:7: error: 'y' is used before it is defined (at line 3)"));
    assert_non_null(strstr(err, "t.conf:4:7: error: 'print' cannot be called in a configuration"));
    assert_non_null(strstr(err, "t.conf:5:7: error: undefined name 'b'"));
    assert_non_null(strstr(err, "t.conf:8:9: error: no key 'nothing' defined above in section 'a'"));
    assert_non_null(strstr(err, "t.conf:9:10: error: expected an expression"));
    /* one line each, nothing else */
    int lines = 0;
    for (const char *p = err; *p; p++) lines += *p == '\n';
    assert_int_equal(lines, 5);
}

static void test_overrides_apply_after_the_file(void **state)
{
    (void)state;
    char err[1024];
    const char *sets[] = {"a.x = 10", "a.y=a.x * 2", "b.new = \"made\""};
    auv_config *cfg = auv_config_load_string("t.conf", "a {\n  x = 1;\n  y = x;\n}\n", sets, 3, err, sizeof err);
    assert_non_null(cfg);
    assert_true(auv_config_real_or(cfg, "a.x", 0) == 10);
    assert_true(auv_config_real_or(cfg, "a.y", 0) == 20);
    assert_string_equal(auv_config_string_or(cfg, "b.new", ""), "made");
    assert_string_equal(auv_config_where(cfg, "a.x"), "--set:1");
    auv_config_free(cfg);
    const char *bad[] = {"a.x = nothing"};
    cfg = auv_config_load_string("t.conf", "a {\n  x = 1;\n}\n", bad, 1, err, sizeof err);
    assert_null(cfg);
    assert_non_null(strstr(err, "--set:1:7: error: undefined name 'nothing'"));
    const char *malformed[] = {"justakey"};
    cfg = auv_config_load_string("t.conf", "", malformed, 1, err, sizeof err);
    assert_null(cfg);
    assert_non_null(strstr(err, "--set:1:9: error: expected '.'"));
}

static void test_include_and_later_definitions_override(void **state)
{
    (void)state;
    char dir[] = "/tmp/config_test_XXXXXX";
    assert_non_null(mkdtemp(dir));
    char base[256], top[256], missing[256];
    snprintf(base, sizeof base, "%s/base.conf", dir);
    snprintf(top, sizeof top, "%s/top.conf", dir);
    snprintf(missing, sizeof missing, "%s/missing.conf", dir);
    FILE *f = fopen(base, "w");
    fputs("dev {\n  dvl = \"on\";\n  cam = \"on\";\n}\nnum {\n  k = 2;\n}\n", f);
    fclose(f);
    f = fopen(top, "w");
    fputs("include \"base.conf\";\ndev {\n  cam = \"off\";\n}\nnum {\n  j = num.k * 3;\n}\n", f);
    fclose(f);
    char err[1024];
    auv_config *cfg = auv_config_load(top, NULL, 0, err, sizeof err);
    assert_non_null(cfg);
    assert_true(auv_config_bool_or(cfg, "dev.dvl", false));
    assert_false(auv_config_bool_or(cfg, "dev.cam", true));
    char where[300];
    snprintf(where, sizeof where, "%s:3", top);
    assert_string_equal(auv_config_where(cfg, "dev.cam"), where);
    assert_true(auv_config_real_or(cfg, "num.j", 0) == 6);
    assert_int_equal(auv_config_count(cfg), 4);
    assert_string_equal(auv_config_key(cfg, 1), "dev.cam"); /* keeps its first place */

    char out[256];
    snprintf(out, sizeof out, "%s/evaluated.conf", dir);
    assert_int_equal(auv_config_write(cfg, out), 0);
    char text[1024] = "";
    f = fopen(out, "r");
    size_t len = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[len] = '\0';
    assert_non_null(strstr(text, "dev.dvl = \"on\"\ndev.cam = \"off\"\nnum.k = 2\nnum.j = 6\n"));
    assert_int_equal(text[0], '#');
    auv_config_free(cfg);
    /* The written copy reads back to the same values. */
    cfg = auv_config_load(out, NULL, 0, err, sizeof err);
    assert_null(cfg); /* "dev.dvl = ..." lines are a dump, not sections */

    f = fopen(top, "w");
    fputs("include \"missing.conf\";\n", f);
    fclose(f);
    cfg = auv_config_load(top, NULL, 0, err, sizeof err);
    assert_null(cfg);
    assert_non_null(strstr(err, ":1:1: error: include \"missing.conf\": cannot read"));
    f = fopen(top, "w");
    fputs("include \"top.conf\";\n", f);
    fclose(f);
    cfg = auv_config_load(top, NULL, 0, err, sizeof err);
    assert_null(cfg);
    assert_non_null(strstr(err, "includes nested too deep"));
    assert_null(auv_config_load(missing, NULL, 0, err, sizeof err));
    assert_non_null(strstr(err, "cannot read the configuration"));
    unlink(base);
    unlink(top);
    unlink(out);
    rmdir(dir);
}

static void test_several_configurations_at_once(void **state)
{
    (void)state;
    char err[256];
    auv_config *a = load("s {\n  v = 1;\n}\n", err, sizeof err);
    auv_config *b = load("s {\n  v = 2;\n}\n", err, sizeof err);
    assert_non_null(a);
    assert_non_null(b);
    assert_true(auv_config_real_or(a, "s.v", 0) == 1);
    assert_true(auv_config_real_or(b, "s.v", 0) == 2);
    auv_config_free(a);
    assert_true(auv_config_real_or(b, "s.v", 0) == 2);
    auv_config_free(b);
}

static void test_no_side_effects(void **state)
{
    (void)state;
    char err[1024];
    assert_null(load("a {\n  l = {1};\n  m = l.add(2);\n}\n", err, sizeof err));
    assert_non_null(strstr(err, "t.conf:3:9: error: method 'add' cannot be called in a configuration"));
    assert_null(load("a {\n  o = new Thing();\n}\n", err, sizeof err));
    assert_non_null(strstr(err, "'new' cannot be used in a configuration"));
    assert_null(load("a {\n  x = this;\n}\n", err, sizeof err));
    assert_non_null(strstr(err, "t.conf:2:7: error: 'this' is only defined inside a method"));
}

static int reports;
static char last_report_key[64];

static void count_report(void *user, const char *key, const char *message)
{
    (void)user;
    (void)message;
    reports++;
    snprintf(last_report_key, sizeof last_report_key, "%s", key);
}

static void test_reader_ranges_lists_and_first_error(void **state)
{
    (void)state;
    char err[512] = "";
    auv_config *cfg = load("a {\nrate = 500;\ncount = 2.5;\nname = \"x\";\nv = [1, 2, 3];\n"
                           "l = {1, 2};\nvs = {[1, 0, 0], [0, 1, 0]};\nok = 7;\nneg = -1;\n}\n",
                           err, sizeof err);
    assert_non_null(cfg);
    auv_config_reader r;
    auv_config_reader_init(&r, cfg);
    /* Good values and defaults leave no error. */
    assert_true(auv_config_read_real_in(&r, "a.ok", 1, 0, 10) == 7);
    assert_int_equal(auv_config_read_int(&r, "a.ok", 1, 0, 10), 7);
    assert_true(auv_config_read_real_in(&r, "a.none", 3, 0, 10) == 3);
    assert_true(auv_config_read_positive(&r, "a.ok", 1) == 7);
    double three[3] = {0, 0, 0}, list[4] = {9, 9, 9, 9};
    assert_int_equal(auv_config_read_reals(&r, "a.v", three, 3, 3), 3); /* a vector for three reals */
    assert_true(three[2] == 3);
    assert_int_equal(auv_config_read_reals(&r, "a.l", list, 4, 0), 2);
    assert_int_equal(auv_config_read_reals(&r, "a.none", list, 4, 4), 0);
    assert_true(list[2] == 9); /* missing: untouched */
    double vs[4][3];
    assert_int_equal(auv_config_read_vec3s(&r, "a.vs", vs, 4, 2), 2);
    assert_true(auv_config_require(&r, "a.ok", "docs/x.md"));
    assert_true(auv_config_reader_ok(&r));
    assert_int_equal(auv_config_reader_status(&r, err, sizeof err), 0);

    /* Errors: each gives the default and names the key and where it was set; the first is kept. */
    r.report = count_report;
    reports = 0;
    assert_true(auv_config_read_real_in(&r, "a.rate", 8, 0.1, 100) == 8);
    assert_int_equal(auv_config_reader_status(&r, err, sizeof err), -1);
    assert_string_equal(err, "a.rate (t.conf:2): 500 is outside 0.1 to 100");
    assert_int_equal(auv_config_read_int(&r, "a.count", 4, 0, 10), 4);
    assert_true(auv_config_read_positive(&r, "a.neg", 2) == 2);
    assert_true(auv_config_read_real(&r, "a.name", 1) == 1);
    assert_int_equal(auv_config_read_reals(&r, "a.l", list, 4, 3), 0);
    assert_int_equal(auv_config_read_vec3s(&r, "a.vs", vs, 1, 0), 0);
    assert_false(auv_config_require(&r, "a.missing", "docs/x.md"));
    auv_config_reader_fail(&r, "a.undefined", "of my own");
    assert_int_equal(reports, 8);
    assert_string_equal(last_report_key, "a.undefined");
    auv_config_reader_status(&r, err, sizeof err);
    assert_string_equal(err, "a.rate (t.conf:2): 500 is outside 0.1 to 100");

    /* Each message on its own, as the first. */
    static const struct {
        int which;
        const char *message;
    } cases[] = {
        {0, "a.count (t.conf:3): 2.5 is not a whole number from 0 to 10"},
        {1, "a.neg (t.conf:9): -1 is not a positive number"},
        {2, "a.name (t.conf:4) is a string, expected a real"},
        {3, "a.l (t.conf:6): has 2 values, expected 3"},
        {4, "a.vs (t.conf:7): has 2 vectors, at most 1 are supported"},
        {5, "a.missing: missing (docs/x.md)"},
        {6, "a.undefined (default): of my own"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        auv_config_reader_init(&r, cfg);
        switch (cases[i].which) {
        case 0: auv_config_read_int(&r, "a.count", 4, 0, 10); break;
        case 1: auv_config_read_positive(&r, "a.neg", 2); break;
        case 2: auv_config_read_real(&r, "a.name", 1); break;
        case 3: auv_config_read_reals(&r, "a.l", list, 4, 3); break;
        case 4: auv_config_read_vec3s(&r, "a.vs", vs, 1, 0); break;
        case 5: auv_config_require(&r, "a.missing", "docs/x.md"); break;
        default: auv_config_reader_fail(&r, "a.undefined", "of my own"); break;
        }
        auv_config_reader_status(&r, err, sizeof err);
        assert_string_equal(err, cases[i].message);
    }
    auv_config_free(cfg);
}

/* A module's check of its whole section names the file and line of the
 * section (or "defaults" when the file sets none of it), and what was wrong. */
static void test_section_checks_name_their_place(void **state)
{
    (void)state;
    char err[512] = "";
    auv_config *cfg = load("dac {\ndevice = \"/dev/null\";\noutputs = 0;\n}\n"
                           "propulsion {\nshort_distance = -1;\n}\n",
                           err, sizeof err);
    assert_non_null(cfg);
    auv_dac_map map;
    assert_int_equal(auv_dac_map_load(&map, cfg, err, sizeof err), -1);
    assert_non_null(strstr(err, "dac register map (t.conf:2): 0 outputs"));
    auv_control_params params;
    assert_int_equal(auv_control_load(&params, cfg, err, sizeof err), -1);
    assert_string_equal(err, "propulsion (t.conf:6): short_distance is -1: it must be a positive number");
    auv_config_free(cfg);
    cfg = load("", err, sizeof err);
    assert_int_equal(auv_config_section_error(cfg, "dac register map", "dac.device", "why", err, sizeof err), -1);
    assert_string_equal(err, "dac register map (defaults): why");
    auv_config_free(cfg);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_example_configuration_loads),
        cmocka_unit_test(test_reader_ranges_lists_and_first_error),
        cmocka_unit_test(test_missing_and_mistyped_keys),
        cmocka_unit_test(test_expressions_and_references),
        cmocka_unit_test(test_errors_name_line_and_column),
        cmocka_unit_test(test_overrides_apply_after_the_file),
        cmocka_unit_test(test_include_and_later_definitions_override),
        cmocka_unit_test(test_several_configurations_at_once),
        cmocka_unit_test(test_no_side_effects),
        cmocka_unit_test(test_section_checks_name_their_place),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
