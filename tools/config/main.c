/* auv-config: evaluates a configuration and prints it.
 *
 *   auv-config FILE [--set section.key=expr]... [--get section.key]... [--dump | --exact]
 *
 * Without --get it prints every key (--dump): "section.key = value" a line. --exact
 * prints a configuration that evaluates to the same, every real exact (for replay).
 * Exit status: 0, 64 usage, 65 errors in the configuration, 1 a missing key. */
#include "config/config.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int usage(void)
{
    fputs("usage: auv-config FILE [--set section.key=expr]... [--get section.key]... [--dump | --exact]\n", stderr);
    return 64;
}

int main(int argc, char **argv)
{
    const char *file = NULL;
    const char **sets = calloc((size_t)argc, sizeof *sets);
    const char **gets = calloc((size_t)argc, sizeof *gets);
    size_t nsets = 0, ngets = 0;
    bool dump = false, exact = false;
    if (!sets || !gets) return 70;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--set") == 0 && i + 1 < argc) sets[nsets++] = argv[++i];
        else if (strncmp(argv[i], "--set=", 6) == 0) sets[nsets++] = argv[i] + 6;
        else if (strcmp(argv[i], "--get") == 0 && i + 1 < argc) gets[ngets++] = argv[++i];
        else if (strcmp(argv[i], "--dump") == 0) dump = true;
        else if (strcmp(argv[i], "--exact") == 0) exact = true;
        else if (argv[i][0] == '-' || file) {
            free(sets);
            free(gets);
            return usage();
        }
        else file = argv[i];
    }
    if (!file) {
        free(sets);
        free(gets);
        return usage();
    }
    static char err[65536];
    auv_config *cfg = auv_config_load(file, sets, nsets, err, sizeof err);
    if (!cfg) {
        fputs(err, stderr);
        free(sets);
        free(gets);
        return 65;
    }
    int status = 0;
    for (size_t i = 0; i < ngets; i++) {
        int n = auv_config_format(cfg, gets[i], NULL, 0);
        if (n < 0) {
            fprintf(stderr, "auv-config: %s is not in %s\n", gets[i], file);
            status = 1;
            continue;
        }
        char *text = malloc((size_t)n + 1);
        if (!text) {
            status = 70;
            break;
        }
        auv_config_format(cfg, gets[i], text, (size_t)n + 1);
        puts(text);
        free(text);
    }
    if (dump || exact || ngets == 0) {
        fflush(stdout);
        if ((exact ? auv_config_write_exact(cfg, "/dev/stdout") : auv_config_write(cfg, "/dev/stdout")) != 0) {
            perror("auv-config: writing the configuration");
            status = 70;
        }
    }
    auv_config_free(cfg);
    free(sets);
    free(gets);
    return status;
}
