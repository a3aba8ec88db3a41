/* The evaluated configuration every process reads.
 *
 * A configuration file (docs/language.md, "Configuration files") is evaluated by the
 * script engine once; processes only see the resulting values, by key
 * "section.key". Getters are typed: asking for a real where the file holds a
 * string is an error that names the key and where it was defined
 * ("propulsion.kp_depth (config/sim.conf:42) is a string, expected a real"),
 * never a silent conversion. A missing key gives the caller's default.
 *
 * Modules read their sections through an auv_config_reader (below): the same
 * getters with a range where one applies, and the first error kept, so a
 * loader reads every key and fails once, naming the key and where it was set.
 *
 * No global state: several configurations can be loaded at once.
 */
#ifndef AUV_CONFIG_H
#define AUV_CONFIG_H

#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct auv_config auv_config;

/* Status of a typed getter. */
enum {
    AUV_CONFIG_OK = 0,
    AUV_CONFIG_MISSING = 1, /* no such key: *out holds the default */
    AUV_CONFIG_TYPE = 2,    /* the key exists with another type: *out holds the default */
};

/* Evaluates FILE with the overrides applied in order ("section.key=expr", each
 * evaluated after the file, so it may use the file's values). Returns NULL on
 * error with every diagnostic, one per line in the FILE:LINE:COL: error: form,
 * written into err (truncated to errlen). */
auv_config *auv_config_load(const char *path, const char *const *overrides, size_t n_overrides,
                            char *err, size_t errlen);
/* The same from text in memory; name is used in diagnostics. */
auv_config *auv_config_load_string(const char *name, const char *text, const char *const *overrides,
                                   size_t n_overrides, char *err, size_t errlen);
void auv_config_free(auv_config *cfg);

/* Message of the last getter that did not return AUV_CONFIG_OK (empty when none). */
const char *auv_config_error(const auv_config *cfg);

bool auv_config_has(const auv_config *cfg, const char *key);
/* Where the key was defined, "FILE:LINE" (NULL when missing). */
const char *auv_config_where(const auv_config *cfg, const char *key);

int auv_config_real(const auv_config *cfg, const char *key, double def, double *out);
/* A string; *out points into cfg and lives as long as it. */
int auv_config_string(const auv_config *cfg, const char *key, const char *def, const char **out);
/* "on", "yes", "true" and nonzero reals are true; "off", "no", "false" and 0 false. */
int auv_config_bool(const auv_config *cfg, const char *key, bool def, bool *out);
int auv_config_vec3(const auv_config *cfg, const char *key, const double def[3], double out[3]);
/* A list of reals: copies up to max of them into out, sets *n to the list's length
 * (which may exceed max). Missing: *n = 0. An element that is not a real is a type error. */
int auv_config_reals(const auv_config *cfg, const char *key, double *out, size_t max, size_t *n);
/* A list of vectors, the same way (each a [x, y, z]). */
int auv_config_vec3s(const auv_config *cfg, const char *key, double (*out)[3], size_t max, size_t *n);

/* Convenience: the value, or def when missing or mistyped (the mistake is still
 * recorded for auv_config_error, and reported by the caller's process library). */
double auv_config_real_or(const auv_config *cfg, const char *key, double def);
const char *auv_config_string_or(const auv_config *cfg, const char *key, const char *def);
bool auv_config_bool_or(const auv_config *cfg, const char *key, bool def);

/* Iteration in definition order: the number of keys, and the i-th "section.key". */
size_t auv_config_count(const auv_config *cfg);
const char *auv_config_key(const auv_config *cfg, size_t i);
/* The value's string form in the language's own syntax, so it reads back:
 * 5, "on", [0, 0.25, 0], {2, 3, 0, 1}. Returns the length written (like snprintf). */
int auv_config_format(const auv_config *cfg, const char *key, char *buf, size_t len);
/* Writes every key as "section.key = value" lines (the form auv-config --dump prints),
 * with the file and overrides it came from in a comment header. 0 or -1 with errno. */
int auv_config_write(const auv_config *cfg, const char *path);
/* Writes a configuration that evaluates to this one exactly: each section's keys as
 * literals, every real with the digits that read back to the same double (the dump
 * above rounds to 15 digits, for reading). What a replay starts a process on. */
int auv_config_write_exact(const auv_config *cfg, const char *path);

/* ------------------------------------------------------------------ reader
 * The one way a module reads its keys. Each getter returns the value, or the
 * default when the key is missing; a mistyped value, or one outside its range,
 * is an error ("key (FILE:LINE): ...", "(default)" for a default out of range)
 * and gives the default too. The first error is kept for the loader to return;
 * report, when set, is told of every one as it happens (the process library
 * logs them). */
typedef struct {
    const auv_config *cfg;
    char error[512]; /* the first error; empty while there is none */
    void (*report)(void *user, const char *key, const char *message);
    void *user;
} auv_config_reader;

void auv_config_reader_init(auv_config_reader *r, const auv_config *cfg);
double auv_config_read_real(auv_config_reader *r, const char *key, double def);
/* A real in [lo, hi]. */
double auv_config_read_real_in(auv_config_reader *r, const char *key, double def, double lo, double hi);
/* A finite real > 0. */
double auv_config_read_positive(auv_config_reader *r, const char *key, double def);
/* A whole number in [lo, hi]. */
int auv_config_read_int(auv_config_reader *r, const char *key, int def, int lo, int hi);
const char *auv_config_read_string(auv_config_reader *r, const char *key, const char *def);
bool auv_config_read_bool(auv_config_reader *r, const char *key, bool def);
void auv_config_read_vec3(auv_config_reader *r, const char *key, const double def[3], double out[3]);
/* A list of reals into out (up to max), returning the list's length; missing:
 * 0 and out untouched. want > 0: exactly want values, else an error (three may
 * be written as a vector [x, y, z]); want 0: any length up to max. */
size_t auv_config_read_reals(auv_config_reader *r, const char *key, double *out, size_t max, size_t want);
/* A list of vectors, the same way (want > 0: exactly want of them). */
size_t auv_config_read_vec3s(auv_config_reader *r, const char *key, double (*out)[3], size_t max, size_t want);
/* A key that must be set: false, with the error "key: missing (see)", when it is not. */
bool auv_config_require(auv_config_reader *r, const char *key, const char *see);
/* An error of the caller's own about key: "key (FILE:LINE): message". */
void auv_config_reader_fail(auv_config_reader *r, const char *key, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
bool auv_config_reader_ok(const auv_config_reader *r);
/* A module's check of its whole section failed (why): -1, with err set to
 * "WHAT (FILE:LINE): why", the place of key, the section's key that stands
 * for it, or "defaults" when the file sets none of it. */
int auv_config_section_error(const auv_config *cfg, const char *what, const char *key, const char *why,
                             char *err, size_t errlen);
/* 0, or -1 with the first error copied into err. */
int auv_config_reader_status(const auv_config_reader *r, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
