/* lib/script: the embedding API (loading, calls from the host, natives,
 * native types, handles, limits, several VMs) and its errors. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "script/script.h"

typedef struct {
    char text[4096];
    size_t len;
} capture;

static void capture_print(void *ud, const char *text, size_t len)
{
    capture *c = ud;
    if (c->len + len < sizeof c->text) {
        memcpy(c->text + c->len, text, len);
        c->len += len;
        c->text[c->len] = '\0';
    }
}

static auv_vm *new_vm(capture *out)
{
    auv_vm_options opt = {0};
    opt.print = capture_print;
    opt.print_ud = out;
    auv_vm *vm = auv_vm_new(&opt);
    assert_non_null(vm);
    return vm;
}

static void test_load_and_call_function(void **state)
{
    (void)state;
    capture out = {0};
    auv_vm *vm = new_vm(&out);
    assert_int_equal(auv_vm_load_string(vm, "t.auv", "add(a, b) { return a + b; }\nhello() { print(\"hi \", 2, \"\\n\"); }\n"), AUV_OK);
    auv_value args[2] = {auv_real(2), auv_real(0.5)}, r;
    assert_int_equal(auv_vm_call(vm, "add", 2, args, &r), AUV_OK);
    assert_int_equal(r.type, AUV_REAL);
    assert_true(r.u.n == 2.5);
    assert_true(auv_vm_has_function(vm, "add", 2));
    assert_false(auv_vm_has_function(vm, "add", 1));
    assert_int_equal(auv_vm_call(vm, "hello", 0, NULL, NULL), AUV_OK);
    assert_string_equal(out.text, "hi 2\n");
    assert_int_equal(auv_vm_call(vm, "nothing", 0, NULL, NULL), AUV_ERR_NOTFOUND);
    assert_non_null(strstr(auv_vm_error(vm), "no function 'nothing'"));
    auv_vm_free(vm);
}

static void test_compile_errors_are_all_reported(void **state)
{
    (void)state;
    auv_vm *vm = new_vm(&(capture){0});
    int rc = auv_vm_load_string(vm, "bad.auv", "main() {\n  x = ;\n  y = undefinedName;\n}\nf( { }\n");
    assert_int_equal(rc, AUV_ERR_COMPILE);
    const char *e = auv_vm_error(vm);
    assert_non_null(strstr(e, "bad.auv:2:7: error: expected an expression"));
    assert_non_null(strstr(e, "bad.auv:3:7: error: undefined name 'undefinedName'"));
    assert_non_null(strstr(e, "bad.auv:5:4: error:"));
    /* Nothing of the failed file stays: the name can be defined again. */
    assert_false(auv_vm_has_function(vm, "main", 0));
    assert_int_equal(auv_vm_load_string(vm, "good.auv", "main() { return 1; }\n"), AUV_OK);
    assert_true(auv_vm_has_function(vm, "main", 0));
    auv_vm_free(vm);
}

static void test_runtime_error_has_place_and_stack_and_vm_goes_on(void **state)
{
    (void)state;
    auv_vm *vm = new_vm(&(capture){0});
    assert_int_equal(auv_vm_load_string(vm, "r.auv", "inner(x) {\n  return x + {};\n}\nouter() { return inner(1); }\nok() { return 7; }\n"),
                     AUV_OK);
    assert_int_equal(auv_vm_call(vm, "outer", 0, NULL, NULL), AUV_ERR_RUNTIME);
    assert_string_equal(auv_vm_error(vm), "r.auv:2: runtime error: cannot apply '+' to a real and a list\n"
                                          "  at inner (r.auv:2)\n"
                                          "  at outer (r.auv:4)\n");
    auv_value r;
    assert_int_equal(auv_vm_call(vm, "ok", 0, NULL, &r), AUV_OK);
    assert_true(r.u.n == 7);
    assert_string_equal(auv_vm_error(vm), "");
    auv_vm_free(vm);
}

static void test_objects_methods_and_members(void **state)
{
    (void)state;
    capture out = {0};
    auv_vm *vm = new_vm(&out);
    assert_int_equal(auv_vm_load_string(vm, "b.auv",
                                        "behavior Go {\n"
                                        "  vector target; real count; list log;\n"
                                        "  method Go(vector t) { target = t; }\n"
                                        "  method onThink(robot, t) { count += 1; log.add(t); return count; }\n"
                                        "  method toString() { return \"Go\" + target; }\n"
                                        "}\n"),
                     AUV_OK);
    auv_value obj, arg = auv_vector(0, 2, -1);
    assert_int_equal(auv_vm_new_object(vm, "Go", 1, &arg, &obj), AUV_OK);
    assert_int_equal(obj.type, AUV_OBJECT);
    assert_string_equal(auv_vm_type_name(vm, obj), "Go");
    auv_value args[2] = {auv_null(), auv_real(1.5)}, r;
    assert_true(auv_vm_has_method(vm, obj, "onThink", 2));
    assert_false(auv_vm_has_method(vm, obj, "onEnter", 2));
    assert_int_equal(auv_vm_call_method(vm, obj, "onThink", 2, args, &r), AUV_OK);
    assert_int_equal(auv_vm_call_method(vm, obj, "onThink", 2, args, &r), AUV_OK);
    assert_true(r.u.n == 2);
    assert_int_equal(auv_vm_call_method(vm, obj, "onEnter", 2, args, &r), AUV_ERR_NOTFOUND);
    auv_value m;
    assert_int_equal(auv_vm_get_member(vm, obj, "target", &m), AUV_OK);
    assert_int_equal(m.type, AUV_VECTOR);
    assert_true(m.u.n == 0 && m.y == 2 && m.z == -1);
    assert_int_equal(auv_vm_get_member(vm, obj, "log", &m), AUV_OK);
    assert_int_equal(auv_list_size(m), 2);
    assert_true(auv_list_get(m, 1).u.n == 1.5);
    assert_int_equal(auv_vm_set_member(vm, obj, "count", auv_real(10)), AUV_OK);
    assert_int_equal(auv_vm_call_method(vm, obj, "onThink", 2, args, &r), AUV_OK);
    assert_true(r.u.n == 11);
    assert_int_equal(auv_vm_get_member(vm, obj, "nope", &m), AUV_ERR_NOTFOUND);
    char text[64];
    assert_int_equal(auv_vm_format(vm, obj, text, sizeof text), 12);
    assert_string_equal(text, "Go[0, 2, -1]");
    assert_int_equal(auv_vm_new_object(vm, "Go", 0, NULL, &obj), AUV_ERR_NOTFOUND);
    assert_int_equal(auv_vm_new_object(vm, "Stop", 0, NULL, &obj), AUV_ERR_NOTFOUND);
    auv_vm_free(vm);
}

/* A native type, as the behavior process registers the robot's state. */
typedef struct {
    double position[3];
    double heading;
    int calls;
} robot_state;

static int robot_position(auv_vm *vm, void *data, auv_value *out)
{
    (void)vm;
    robot_state *r = data;
    *out = auv_vector(r->position[0], r->position[1], r->position[2]);
    return AUV_OK;
}

static int robot_heading(auv_vm *vm, void *data, auv_value *out)
{
    (void)vm;
    *out = auv_real(((robot_state *)data)->heading);
    return AUV_OK;
}

static int robot_set_heading(auv_vm *vm, void *data, auv_value v)
{
    if (v.type != AUV_REAL) return auv_vm_raise(vm, "heading must be a real");
    ((robot_state *)data)->heading = v.u.n;
    return AUV_OK;
}

static int robot_distance(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)argc;
    auv_native_type *t = ud;
    robot_state *r = auv_native_data(*self, t);
    if (!r || argv[0].type != AUV_VECTOR) return auv_vm_raise(vm, "distance() takes a vector");
    r->calls++;
    double dx = argv[0].u.n - r->position[0], dy = argv[0].y - r->position[1], dz = argv[0].z - r->position[2];
    *ret = auv_real(sqrt(dx * dx + dy * dy + dz * dz));
    return AUV_OK;
}

static int native_scale(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self;
    (void)argc;
    if (argv[0].type != AUV_REAL) return auv_vm_raise(vm, "scale() takes a real");
    *ret = auv_real(argv[0].u.n * *(double *)ud);
    return AUV_OK;
}

static void test_natives_and_native_types(void **state)
{
    (void)state;
    auv_vm *vm = new_vm(&(capture){0});
    double factor = 3;
    assert_int_equal(auv_vm_register_function(vm, "scale", 1, native_scale, &factor), AUV_OK);
    auv_native_type *t = auv_vm_register_type(vm, "robot", sizeof(robot_state), NULL);
    assert_non_null(t);
    assert_int_equal(auv_type_member(t, "position", robot_position, NULL), AUV_OK);
    assert_int_equal(auv_type_member(t, "heading", robot_heading, robot_set_heading), AUV_OK);
    assert_int_equal(auv_type_method(t, "distance", 1, robot_distance, t), AUV_OK);
    assert_int_equal(auv_vm_load_string(vm, "n.auv",
                                        "think(robot) {\n"
                                        "  d = robot.distance([3, 4, -1]);\n"
                                        "  robot.heading = robot.heading + 1;\n"
                                        "  return scale(d) + robot.position.z;\n"
                                        "}\n"
                                        "bad(robot) {\n  robot.position = 1;\n}\n"
                                        "wrong(robot) {\n  return robot.distance(1);\n}\n"),
                     AUV_OK);
    auv_value robot, r;
    robot_state *data = NULL;
    assert_int_equal(auv_vm_new_native(vm, t, &robot, (void **)&data), AUV_OK);
    data->position[2] = -1;
    data->heading = 0.5;
    assert_int_equal(auv_vm_call(vm, "think", 1, &robot, &r), AUV_OK);
    assert_true(r.u.n == 14);
    assert_true(data->heading == 1.5);
    assert_int_equal(data->calls, 1);
    assert_int_equal(auv_vm_call(vm, "bad", 1, &robot, &r), AUV_ERR_RUNTIME);
    assert_non_null(strstr(auv_vm_error(vm), "n.auv:7: runtime error: member 'position' of robot is read-only"));
    assert_int_equal(auv_vm_call(vm, "wrong", 1, &robot, &r), AUV_ERR_RUNTIME);
    assert_non_null(strstr(auv_vm_error(vm), "n.auv:10: runtime error: distance() takes a vector"));
    assert_non_null(strstr(auv_vm_error(vm), "  at wrong (n.auv:10)"));
    auv_vm_free(vm);
}

/* Host memory a native owns counts in the heap: the collector runs when it
 * adds up (the behavior's camera frames), and the cap holds it. */
static int g_held_live;
static void free_held(void *d)
{
    free(*(void **)d);
    g_held_live--;
}

static void test_native_holding_host_memory_is_collected(void **state)
{
    (void)state;
    auv_vm_options o = {.budget = 1000000, .memory_limit = 8u << 20};
    auv_vm *vm = auv_vm_new(&o);
    assert_non_null(vm);
    auv_native_type *t = auv_vm_register_type(vm, "frame", sizeof(void *), free_held);
    size_t before = auv_vm_memory(vm);
    auv_value v;
    void **data;
    assert_int_equal(auv_vm_new_native_holding(vm, t, 50000, &v, (void **)&data), AUV_OK);
    *data = malloc(50000);
    g_held_live = 1;
    assert_true(auv_vm_memory(vm) >= before + 50000);
    /* A thousand frames of 50 kB, none kept: 50 MB made, and the heap never holds more
     * than a few MB of them (uncounted, all thousand would wait for one collection). */
    int most = 0;
    for (int i = 0; i < 1000; i++) {
        assert_int_equal(auv_vm_new_native_holding(vm, t, 50000, &v, (void **)&data), AUV_OK);
        *data = malloc(50000);
        g_held_live++;
        if (g_held_live > most) most = g_held_live;
    }
    assert_true(most < 80);
    assert_true(auv_vm_memory(vm) < (4u << 20));
    /* More than the cap in one object is refused. */
    assert_int_not_equal(auv_vm_new_native_holding(vm, t, 9u << 20, &v, (void **)&data), AUV_OK);
    auv_vm_free(vm);
    assert_int_equal(g_held_live, 0);
}

static void test_handles_keep_objects_alive(void **state)
{
    (void)state;
    auv_vm *vm = new_vm(&(capture){0});
    assert_int_equal(auv_vm_load_string(vm, "h.auv",
                                        "class Box { list items; method fill(n) { for (i = 0; i < n; i += 1) items.add(\"item \" + i); } }\n"
                                        "churn() { for (i = 0; i < 20000; i += 1) { s = \"garbage \" + i; } }\n"),
                     AUV_OK);
    auv_value box;
    assert_int_equal(auv_vm_new_object(vm, "Box", 0, NULL, &box), AUV_OK);
    auv_handle *h = auv_vm_hold(vm, box);
    auv_value n = auv_real(100);
    assert_int_equal(auv_vm_call_method(vm, auv_handle_value(h), "fill", 1, &n, NULL), AUV_OK);
    size_t before = auv_vm_memory(vm);
    for (int k = 0; k < 5; k++) assert_int_equal(auv_vm_call(vm, "churn", 0, NULL, NULL), AUV_OK);
    auv_vm_gc(vm);
    assert_true(auv_vm_memory(vm) <= before + 4096); /* the garbage is gone, the box is not */
    auv_value items;
    assert_int_equal(auv_vm_get_member(vm, auv_handle_value(h), "items", &items), AUV_OK);
    assert_int_equal(auv_list_size(items), 100);
    size_t len;
    assert_string_equal(auv_value_string(auv_list_get(items, 99), &len), "item 99");
    auv_vm_release(vm, h);
    auv_vm_gc(vm);
    assert_true(auv_vm_memory(vm) < before / 2);
    auv_vm_free(vm);
}

static void test_limits_are_errors_and_vm_stays_usable(void **state)
{
    (void)state;
    auv_vm_options opt = {0};
    opt.budget = 10000;
    opt.max_depth = 100;
    opt.memory_limit = 2u << 20;
    auv_vm *vm = auv_vm_new(&opt);
    assert_non_null(vm);
    assert_int_equal(auv_vm_load_string(vm, "l.auv",
                                        "spin() {\n  while (1) { }\n}\n"
                                        "deep(n) {\n  return deep(n + 1);\n}\n"
                                        "hog() {\n  l = {};\n  while (1) l.add(\"abcdefghijklmnop\" + l.size());\n}\n"
                                        "fine() { s = 0; for (i = 0; i < 1000; i += 1) s += i; return s; }\n"),
                     AUV_OK);
    auv_value r;
    assert_int_equal(auv_vm_call(vm, "spin", 0, NULL, &r), AUV_ERR_RUNTIME);
    assert_non_null(strstr(auv_vm_error(vm), "l.auv:2: runtime error: instruction budget exceeded"));
    assert_int_equal(auv_vm_call(vm, "fine", 0, NULL, &r), AUV_OK);
    assert_true(r.u.n == 499500);
    assert_int_equal(auv_vm_call(vm, "deep", 1, &r, &r), AUV_ERR_RUNTIME);
    assert_non_null(strstr(auv_vm_error(vm), "l.auv:5: runtime error: stack overflow"));
    assert_int_equal(auv_vm_call(vm, "fine", 0, NULL, &r), AUV_OK);
    auv_vm_set_limits(vm, 100000000, 0, 0);
    assert_int_equal(auv_vm_call(vm, "hog", 0, NULL, &r), AUV_ERR_RUNTIME);
    assert_non_null(strstr(auv_vm_error(vm), "l.auv:9: runtime error: out of memory"));
    auv_vm_gc(vm);
    assert_true(auv_vm_memory(vm) < (1u << 20));
    assert_int_equal(auv_vm_call(vm, "fine", 0, NULL, &r), AUV_OK);
    assert_true(r.u.n == 499500);
    auv_vm_free(vm);
}

static void test_several_vms_are_independent(void **state)
{
    (void)state;
    capture a = {0}, b = {0};
    auv_vm *x = new_vm(&a), *y = new_vm(&b);
    assert_int_equal(auv_vm_load_string(x, "x.auv", "real n = 1;\nshow() { print(\"x\", n); n += 1; }\n"), AUV_OK);
    assert_int_equal(auv_vm_load_string(y, "y.auv", "real n = 100;\nshow() { print(\"y\", n); }\n"), AUV_OK);
    assert_int_equal(auv_vm_call(x, "show", 0, NULL, NULL), AUV_OK);
    assert_int_equal(auv_vm_call(y, "show", 0, NULL, NULL), AUV_OK);
    assert_int_equal(auv_vm_call(x, "show", 0, NULL, NULL), AUV_OK);
    assert_string_equal(a.text, "x1x2");
    assert_string_equal(b.text, "y100");
    auv_value g;
    assert_int_equal(auv_vm_get_global(x, "n", &g), AUV_OK);
    assert_true(g.u.n == 3);
    assert_int_equal(auv_vm_set_global(y, "n", auv_real(5)), AUV_OK);
    assert_int_equal(auv_vm_set_global(y, "PI", auv_real(5)), AUV_ERR_NOTFOUND);
    auv_vm_free(x);
    assert_int_equal(auv_vm_call(y, "show", 0, NULL, NULL), AUV_OK);
    assert_string_equal(b.text, "y100y5");
    auv_vm_free(y);
}

static void test_host_strings_and_lists(void **state)
{
    (void)state;
    auv_vm *vm = new_vm(&(capture){0});
    assert_int_equal(auv_vm_load_string(vm, "s.auv", "describe(l) { return \"n=\" + l.size() + \" \" + l; }\n"), AUV_OK);
    auv_value l, s, r;
    assert_int_equal(auv_vm_list(vm, &l), AUV_OK);
    auv_handle *h = auv_vm_hold(vm, l);
    assert_int_equal(auv_vm_string(vm, "abc", 3, &s), AUV_OK);
    assert_int_equal(auv_vm_list_add(vm, l, s), AUV_OK);
    assert_int_equal(auv_vm_list_add(vm, l, auv_real(0.1)), AUV_OK);
    assert_int_equal(auv_vm_list_add(vm, auv_real(1), s), AUV_ERR_ARGS);
    assert_int_equal(auv_vm_call(vm, "describe", 1, &l, &r), AUV_OK);
    size_t len;
    assert_string_equal(auv_value_string(r, &len), "n=2 {abc, 0.1}");
    assert_int_equal(len, 14);
    auv_vm_release(vm, h);
    char buf[32];
    assert_int_equal(auv_format_real(0.1 + 0.2, buf, sizeof buf), 19);
    assert_string_equal(buf, "0.30000000000000004");
    auv_format_real(1e21, buf, sizeof buf);
    assert_string_equal(buf, "1e+21");
    auv_format_real(-30, buf, sizeof buf);
    assert_string_equal(buf, "-30");
    auv_vm_free(vm);
}

static void test_script_calls_host_which_calls_script(void **state)
{
    (void)state;
    capture out = {0};
    auv_vm *vm = new_vm(&out);
    assert_int_equal(auv_vm_load_string(vm, "re.auv", "class T { method toString() { return \"T\" + depth(); } }\n"
                                                        "depth() { return 1; }\n"
                                                        "show() { print(new T(), \" \", {new T()}, \"\\n\"); }\n"),
                     AUV_OK);
    assert_int_equal(auv_vm_call(vm, "show", 0, NULL, NULL), AUV_OK);
    assert_string_equal(out.text, "T1 {T1}\n");
    auv_vm_free(vm);
}

static void test_load_file_errors(void **state)
{
    (void)state;
    auv_vm *vm = new_vm(&(capture){0});
    assert_int_equal(auv_vm_load_file(vm, "/nonexistent/x.auv"), AUV_ERR_IO);
    assert_non_null(strstr(auv_vm_error(vm), "/nonexistent/x.auv: error: cannot read the file"));
    auv_vm_free(vm);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_load_and_call_function),
        cmocka_unit_test(test_compile_errors_are_all_reported),
        cmocka_unit_test(test_runtime_error_has_place_and_stack_and_vm_goes_on),
        cmocka_unit_test(test_objects_methods_and_members),
        cmocka_unit_test(test_natives_and_native_types),
        cmocka_unit_test(test_native_holding_host_memory_is_collected),
        cmocka_unit_test(test_handles_keep_objects_alive),
        cmocka_unit_test(test_limits_are_errors_and_vm_stays_usable),
        cmocka_unit_test(test_several_vms_are_independent),
        cmocka_unit_test(test_host_strings_and_lists),
        cmocka_unit_test(test_script_calls_host_which_calls_script),
        cmocka_unit_test(test_load_file_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
