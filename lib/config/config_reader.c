/* The typed reader every module reads its section with (config.h): the getters
 * of config.c, a range where one applies, and the first error kept. */
#include "config/config.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

void auv_config_reader_init(auv_config_reader *r, const auv_config *cfg)
{
    memset(r, 0, sizeof *r);
    r->cfg = cfg;
}

static void record(auv_config_reader *r, const char *key, const char *message)
{
    if (!r->error[0]) snprintf(r->error, sizeof r->error, "%s", message);
    if (r->report) r->report(r->user, key, message);
}

/* Where key is set ("FILE:LINE"), or unset, what stands for it. */
static const char *place(const auv_config *cfg, const char *key, const char *unset)
{
    const char *where = auv_config_where(cfg, key);
    return where ? where : unset;
}

void auv_config_reader_fail(auv_config_reader *r, const char *key, const char *fmt, ...)
{
    char why[400], message[sizeof r->error];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    snprintf(message, sizeof message, "%s (%s): %s", key, place(r->cfg, key, "default"), why);
    record(r, key, message);
}

int auv_config_section_error(const auv_config *cfg, const char *what, const char *key, const char *why,
                             char *err, size_t errlen)
{
    snprintf(err, errlen, "%s (%s): %s", what, place(cfg, key, "defaults"), why);
    return -1;
}

/* A getter's status: a missing key keeps the default, a mistyped one is an error
 * (the configuration's message names the key, where it is and what was expected). */
static bool got(auv_config_reader *r, const char *key, int status)
{
    if (status == AUV_CONFIG_TYPE) record(r, key, auv_config_error(r->cfg));
    return status == AUV_CONFIG_OK;
}

double auv_config_read_real(auv_config_reader *r, const char *key, double def)
{
    double v;
    got(r, key, auv_config_real(r->cfg, key, def, &v));
    return v;
}

double auv_config_read_real_in(auv_config_reader *r, const char *key, double def, double lo, double hi)
{
    double v = auv_config_read_real(r, key, def);
    if (!(v >= lo && v <= hi)) {
        auv_config_reader_fail(r, key, "%g is outside %g to %g", v, lo, hi);
        return def;
    }
    return v;
}

double auv_config_read_positive(auv_config_reader *r, const char *key, double def)
{
    double v = auv_config_read_real(r, key, def);
    if (!isfinite(v) || v <= 0) {
        auv_config_reader_fail(r, key, "%g is not a positive number", v);
        return def;
    }
    return v;
}

int auv_config_read_int(auv_config_reader *r, const char *key, int def, int lo, int hi)
{
    double v = auv_config_read_real(r, key, def);
    if (v != floor(v) || !(v >= lo && v <= hi)) {
        auv_config_reader_fail(r, key, "%g is not a whole number from %d to %d", v, lo, hi);
        return def;
    }
    return (int)v;
}

const char *auv_config_read_string(auv_config_reader *r, const char *key, const char *def)
{
    const char *v;
    got(r, key, auv_config_string(r->cfg, key, def, &v));
    return v;
}

bool auv_config_read_bool(auv_config_reader *r, const char *key, bool def)
{
    bool v;
    got(r, key, auv_config_bool(r->cfg, key, def, &v));
    return v;
}

void auv_config_read_vec3(auv_config_reader *r, const char *key, const double def[3], double out[3])
{
    got(r, key, auv_config_vec3(r->cfg, key, def, out));
}

/* A list's length against what the caller wants (exactly want, or up to max). */
static bool counted(auv_config_reader *r, const char *key, size_t n, size_t max, size_t want, const char *what)
{
    if (want && n != want)
        auv_config_reader_fail(r, key, "has %zu %s, expected %zu", n, what, want);
    else if (n > max)
        auv_config_reader_fail(r, key, "has %zu %s, at most %zu are supported", n, what, max);
    else
        return true;
    return false;
}

size_t auv_config_read_reals(auv_config_reader *r, const char *key, double *out, size_t max, size_t want)
{
    double v[3];
    static const double none[3] = {0, 0, 0};
    if (want == 3 && max >= 3 && auv_config_vec3(r->cfg, key, none, v) == AUV_CONFIG_OK) {
        memcpy(out, v, sizeof v);
        return 3;
    }
    size_t n = 0;
    if (!got(r, key, auv_config_reals(r->cfg, key, out, max, &n))) return 0;
    if (!counted(r, key, n, max, want, "values")) return 0;
    return n;
}

size_t auv_config_read_vec3s(auv_config_reader *r, const char *key, double (*out)[3], size_t max, size_t want)
{
    size_t n = 0;
    if (!got(r, key, auv_config_vec3s(r->cfg, key, out, max, &n))) return 0;
    if (!counted(r, key, n, max, want, "vectors")) return 0;
    return n;
}

bool auv_config_require(auv_config_reader *r, const char *key, const char *see)
{
    if (auv_config_has(r->cfg, key)) return true;
    char message[sizeof r->error];
    snprintf(message, sizeof message, "%s: missing (%s)", key, see);
    record(r, key, message);
    return false;
}

bool auv_config_reader_ok(const auv_config_reader *r) { return !r->error[0]; }

int auv_config_reader_status(const auv_config_reader *r, char *err, size_t errlen)
{
    if (!r->error[0]) return 0;
    if (err && errlen) snprintf(err, errlen, "%s", r->error);
    return -1;
}
