/* auv-script: compiles a mission script and runs its main().
 *
 *   auv-script [--budget N] [--memory MB] [--depth N] [--disassemble] FILE.auv
 *
 * Exit status: 0 success, 64 usage, 65 compile errors, 66 unreadable file,
 * 70 runtime error. The vehicle built-ins (setWaypoint, leave, ...) belong to
 * the behavior process; here they are stand-ins that print what they would do. */
#include "script/script.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

enum { EX_OK = 0, EX_USAGE = 64, EX_DATAERR = 65, EX_NOINPUT = 66, EX_SOFTWARE = 70 };

static int stand_in(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)self;
    (void)ret;
    char line[1024];
    size_t len = (size_t)snprintf(line, sizeof line, "[stand-in] %s(", (const char *)ud);
    for (int i = 0; i < argc && len < sizeof line; i++) {
        if (i) len += (size_t)snprintf(line + len, sizeof line - len, ", ");
        if (len >= sizeof line) break;
        int n = auv_vm_format(vm, argv[i], line + len, sizeof line - len);
        if (n < 0) return AUV_ERR_RUNTIME;
        len += (size_t)n;
    }
    if (len < sizeof line) snprintf(line + len, sizeof line - len, ")\n");
    fputs(line, stdout);
    return AUV_OK;
}

static int stand_in_now(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv, auv_value *ret)
{
    (void)vm, (void)ud, (void)self, (void)argc, (void)argv;
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    *ret = auv_real((double)ts.tv_sec + (double)ts.tv_nsec * 1e-9);
    return AUV_OK;
}

static void print_line(void *ud, const char *line)
{
    fputs(line, (FILE *)ud);
}

static int usage(void)
{
    fputs("usage: auv-script [--budget N] [--memory MB] [--depth N] [--disassemble] FILE.auv\n", stderr);
    return EX_USAGE;
}

int main(int argc, char **argv)
{
    auv_vm_options opt = {0};
    bool disassemble = false;
    const char *file = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        char *end = NULL;
        if (strcmp(a, "--budget") == 0 && i + 1 < argc) {
            opt.budget = strtoull(argv[++i], &end, 10);
            if (*end || !opt.budget) return usage();
        } else if (strcmp(a, "--memory") == 0 && i + 1 < argc) {
            unsigned long mb = strtoul(argv[++i], &end, 10);
            if (*end || !mb || mb > 1u << 20) return usage();
            opt.memory_limit = (size_t)mb << 20;
        } else if (strcmp(a, "--depth") == 0 && i + 1 < argc) {
            opt.max_depth = (int)strtol(argv[++i], &end, 10);
            if (*end || opt.max_depth <= 0) return usage();
        } else if (strcmp(a, "--disassemble") == 0) {
            disassemble = true;
        } else if (a[0] == '-' && a[1]) {
            return usage();
        } else if (!file) {
            file = a;
        } else {
            return usage();
        }
    }
    if (!file) return usage();
    auv_vm *vm = auv_vm_new(&opt);
    if (!vm) {
        fputs("auv-script: out of memory\n", stderr);
        return EX_SOFTWARE;
    }
    static const char *const vehicle[][2] = {
        {"setWaypoint", "2"}, {"startFrontCamera", "1"}, {"startDownCamera", "1"}, {"stopCamera", "0"},
        {"leave", "0"},       {"saveImage", "2"},        {"queueBehavior", "1"}, {"dropMarker", "0"},
    };
    for (size_t i = 0; i < sizeof vehicle / sizeof vehicle[0]; i++)
        auv_vm_register_function(vm, vehicle[i][0], atoi(vehicle[i][1]), stand_in, (void *)vehicle[i][0]);
    auv_vm_register_function(vm, "now", 0, stand_in_now, NULL);

    int status = EX_OK;
    int rc = auv_vm_load_file(vm, file);
    if (rc == AUV_OK && disassemble) auv_vm_disassemble(vm, print_line, stdout);
    if (rc == AUV_OK && !disassemble) {
        if (!auv_vm_has_function(vm, "main", 0)) {
            fprintf(stderr, "%s: error: no main() to run\n", file);
            status = EX_DATAERR;
        } else {
            rc = auv_vm_call(vm, "main", 0, NULL, NULL);
        }
    }
    fflush(stdout);
    if (rc != AUV_OK) {
        fputs(auv_vm_error(vm), stderr);
        status = rc == AUV_ERR_COMPILE ? EX_DATAERR : rc == AUV_ERR_IO ? EX_NOINPUT : EX_SOFTWARE;
    }
    auv_vm_free(vm);
    return status;
}
