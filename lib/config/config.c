/* The evaluated configuration (config.h). The file is evaluated once by the
 * script engine (lib/script); its keys are then copied out of the VM into
 * plain C values, so a configuration holds no VM and costs nothing to read. */
#include "config/config.h"

#include "script/script.h"

#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NEWTONS_PER_POUND 4.4482216152605

typedef struct cval {
    auv_type type;
    double n;
    double v[3];
    char *s;
    struct cval *items;
    size_t count;
} cval;

typedef struct entry {
    char *key;
    char *where;
    cval val;
} entry;

struct auv_config {
    entry *entries;
    size_t count;
    char *origin; /* "FILE" and the overrides, for the written copy's header */
    char error[512];
};

static void cval_free(cval *v)
{
    free(v->s);
    for (size_t i = 0; i < v->count; i++) cval_free(&v->items[i]);
    free(v->items);
}

static bool copy_value(auv_value in, cval *out, int depth)
{
    memset(out, 0, sizeof *out);
    out->type = (auv_type)in.type;
    switch (in.type) {
    case AUV_REAL: out->n = in.u.n; return true;
    case AUV_VECTOR:
        out->v[0] = in.u.n;
        out->v[1] = in.y;
        out->v[2] = in.z;
        return true;
    case AUV_STRING: {
        size_t len;
        const char *s = auv_value_string(in, &len);
        out->s = malloc(len + 1);
        if (!out->s) return false;
        memcpy(out->s, s, len);
        out->s[len] = '\0';
        return true;
    }
    case AUV_LIST: {
        if (depth > 32) return false;
        out->count = auv_list_size(in);
        out->items = calloc(out->count ? out->count : 1, sizeof *out->items);
        if (!out->items) return false;
        for (size_t i = 0; i < out->count; i++)
            if (!copy_value(auv_list_get(in, i), &out->items[i], depth + 1)) return false;
        return true;
    }
    default: out->type = AUV_NULL; return true;
    }
}

static void put_error(char *err, size_t errlen, const char *text)
{
    if (err && errlen) snprintf(err, errlen, "%s", text);
}

static auv_config *load(const char *name, const char *text, const char *const *overrides, size_t n_overrides, char *err,
                        size_t errlen)
{
    put_error(err, errlen, "");
    auv_vm *vm = auv_vm_new(NULL);
    if (!vm) {
        put_error(err, errlen, "out of memory");
        return NULL;
    }
    auv_vm_define_constant(vm, "NEWTONS_PER_POUND", auv_real(NEWTONS_PER_POUND));
    int rc = auv_vm_load_config(vm, name, text);
    for (size_t i = 0; rc == AUV_OK && i < n_overrides; i++) rc = auv_vm_config_override(vm, overrides[i]);
    if (rc != AUV_OK) {
        put_error(err, errlen, auv_vm_error(vm));
        auv_vm_free(vm);
        return NULL;
    }
    auv_config *cfg = calloc(1, sizeof *cfg);
    int n = auv_vm_global_count(vm);
    if (cfg) cfg->entries = calloc((size_t)n + 1, sizeof *cfg->entries);
    size_t olen = strlen(name) + 1;
    for (size_t i = 0; i < n_overrides; i++) olen += strlen(overrides[i]) + 8;
    if (cfg) cfg->origin = malloc(olen);
    bool ok = cfg && cfg->entries && cfg->origin;
    if (ok) {
        size_t at = (size_t)snprintf(cfg->origin, olen, "%s", name);
        for (size_t i = 0; i < n_overrides; i++) at += (size_t)snprintf(cfg->origin + at, olen - at, " --set %s", overrides[i]);
    }
    for (int i = 0; ok && i < n; i++) {
        if (auv_vm_global_is_constant(vm, i)) continue;
        entry *e = &cfg->entries[cfg->count];
        char where[4096];
        snprintf(where, sizeof where, "%s:%d", auv_vm_global_file(vm, i), auv_vm_global_line(vm, i));
        e->key = strdup(auv_vm_global_name(vm, i));
        e->where = strdup(where);
        ok = e->key && e->where && copy_value(auv_vm_global_value(vm, i), &e->val, 0);
        cfg->count++;
    }
    auv_vm_free(vm);
    if (!ok) {
        auv_config_free(cfg);
        put_error(err, errlen, "out of memory");
        return NULL;
    }
    return cfg;
}

auv_config *auv_config_load(const char *path, const char *const *overrides, size_t n_overrides, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        char msg[4200];
        snprintf(msg, sizeof msg, "%s: error: cannot read the configuration: %s\n", path, strerror(errno));
        put_error(err, errlen, msg);
        return NULL;
    }
    fclose(f);
    return load(path, NULL, overrides, n_overrides, err, errlen);
}

auv_config *auv_config_load_string(const char *name, const char *text, const char *const *overrides, size_t n_overrides,
                                   char *err, size_t errlen)
{
    return load(name, text ? text : "", overrides, n_overrides, err, errlen);
}

void auv_config_free(auv_config *cfg)
{
    if (!cfg) return;
    for (size_t i = 0; i < cfg->count; i++) {
        free(cfg->entries[i].key);
        free(cfg->entries[i].where);
        cval_free(&cfg->entries[i].val);
    }
    free(cfg->entries);
    free(cfg->origin);
    free(cfg);
}

const char *auv_config_error(const auv_config *cfg) { return cfg->error; }

static const entry *find(const auv_config *cfg, const char *key)
{
    for (size_t i = 0; i < cfg->count; i++)
        if (strcmp(cfg->entries[i].key, key) == 0) return &cfg->entries[i];
    return NULL;
}

bool auv_config_has(const auv_config *cfg, const char *key) { return find(cfg, key) != NULL; }

const char *auv_config_where(const auv_config *cfg, const char *key)
{
    const entry *e = find(cfg, key);
    return e ? e->where : NULL;
}

static const char *type_text(const cval *v)
{
    switch (v->type) {
    case AUV_REAL: return "a real";
    case AUV_VECTOR: return "a vector";
    case AUV_STRING: return "a string";
    case AUV_LIST: return "a list";
    default: return "null";
    }
}

/* The getters record their last failure; the configuration is otherwise read-only. */
static int fail(const auv_config *cfg, int status, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static int fail(const auv_config *cfg, int status, const char *fmt, ...)
{
    auv_config *m = (auv_config *)cfg;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m->error, sizeof m->error, fmt, ap);
    va_end(ap);
    return status;
}

static int mistyped(const auv_config *cfg, const entry *e, const char *expected)
{
    return fail(cfg, AUV_CONFIG_TYPE, "%s (%s) is %s, expected %s", e->key, e->where, type_text(&e->val), expected);
}

static int missing(const auv_config *cfg, const char *key)
{
    return fail(cfg, AUV_CONFIG_MISSING, "%s is not in the configuration", key);
}

int auv_config_real(const auv_config *cfg, const char *key, double def, double *out)
{
    const entry *e = find(cfg, key);
    *out = def;
    if (!e) return missing(cfg, key);
    if (e->val.type != AUV_REAL) return mistyped(cfg, e, "a real");
    *out = e->val.n;
    return AUV_CONFIG_OK;
}

int auv_config_string(const auv_config *cfg, const char *key, const char *def, const char **out)
{
    const entry *e = find(cfg, key);
    *out = def;
    if (!e) return missing(cfg, key);
    if (e->val.type != AUV_STRING) return mistyped(cfg, e, "a string");
    *out = e->val.s;
    return AUV_CONFIG_OK;
}

int auv_config_bool(const auv_config *cfg, const char *key, bool def, bool *out)
{
    const entry *e = find(cfg, key);
    *out = def;
    if (!e) return missing(cfg, key);
    if (e->val.type == AUV_REAL) {
        *out = e->val.n != 0;
        return AUV_CONFIG_OK;
    }
    if (e->val.type == AUV_STRING) {
        static const char *const yes[] = {"on", "yes", "true"}, *const no[] = {"off", "no", "false"};
        for (int i = 0; i < 3; i++) {
            if (strcmp(e->val.s, yes[i]) == 0) {
                *out = true;
                return AUV_CONFIG_OK;
            }
            if (strcmp(e->val.s, no[i]) == 0) {
                *out = false;
                return AUV_CONFIG_OK;
            }
        }
        return fail(cfg, AUV_CONFIG_TYPE, "%s (%s) is \"%s\", expected \"on\"/\"off\", \"yes\"/\"no\", \"true\"/\"false\" or a number",
                    e->key, e->where, e->val.s);
    }
    return mistyped(cfg, e, "\"on\" or \"off\" (or a number)");
}

int auv_config_vec3(const auv_config *cfg, const char *key, const double def[3], double out[3])
{
    const entry *e = find(cfg, key);
    memcpy(out, def, 3 * sizeof *out);
    if (!e) return missing(cfg, key);
    if (e->val.type != AUV_VECTOR) return mistyped(cfg, e, "a vector [x, y, z]");
    memcpy(out, e->val.v, 3 * sizeof *out);
    return AUV_CONFIG_OK;
}

int auv_config_reals(const auv_config *cfg, const char *key, double *out, size_t max, size_t *n)
{
    const entry *e = find(cfg, key);
    *n = 0;
    if (!e) return missing(cfg, key);
    if (e->val.type != AUV_LIST) return mistyped(cfg, e, "a list of reals");
    for (size_t i = 0; i < e->val.count; i++)
        if (e->val.items[i].type != AUV_REAL)
            return fail(cfg, AUV_CONFIG_TYPE, "%s (%s): item %zu is %s, expected a list of reals", e->key, e->where, i,
                        type_text(&e->val.items[i]));
    for (size_t i = 0; i < e->val.count && i < max; i++) out[i] = e->val.items[i].n;
    *n = e->val.count;
    return AUV_CONFIG_OK;
}

int auv_config_vec3s(const auv_config *cfg, const char *key, double (*out)[3], size_t max, size_t *n)
{
    const entry *e = find(cfg, key);
    *n = 0;
    if (!e) return missing(cfg, key);
    if (e->val.type != AUV_LIST) return mistyped(cfg, e, "a list of vectors");
    for (size_t i = 0; i < e->val.count; i++)
        if (e->val.items[i].type != AUV_VECTOR)
            return fail(cfg, AUV_CONFIG_TYPE, "%s (%s): item %zu is %s, expected a list of vectors", e->key, e->where, i,
                        type_text(&e->val.items[i]));
    for (size_t i = 0; i < e->val.count && i < max; i++) memcpy(out[i], e->val.items[i].v, sizeof out[i]);
    *n = e->val.count;
    return AUV_CONFIG_OK;
}

double auv_config_real_or(const auv_config *cfg, const char *key, double def)
{
    double v;
    auv_config_real(cfg, key, def, &v);
    return v;
}

const char *auv_config_string_or(const auv_config *cfg, const char *key, const char *def)
{
    const char *v;
    auv_config_string(cfg, key, def, &v);
    return v;
}

bool auv_config_bool_or(const auv_config *cfg, const char *key, bool def)
{
    bool v;
    auv_config_bool(cfg, key, def, &v);
    return v;
}

size_t auv_config_count(const auv_config *cfg) { return cfg->count; }

const char *auv_config_key(const auv_config *cfg, size_t i) { return i < cfg->count ? cfg->entries[i].key : NULL; }

/* Reals print with 15 significant digits, the precision a decimal number in
 * the file carries, so that binary rounding does not show: 0.5/(0.5-0.4)
 * prints 5 (the double is 5.000000000000001; the getters give it exactly). */
static void format_real(double n, char *buf, size_t len, bool exact)
{
    char shortest[32];
    auv_format_real(n, shortest, sizeof shortest);
    snprintf(buf, len, "%.15g", n);
    if (exact || strlen(shortest) < strlen(buf)) snprintf(buf, len, "%s", shortest);
}

/* Appends the value in the language's syntax; returns the full length wanted. */
/* exact: reals with the fewest digits that read back to the same double. */
static size_t format_value(const cval *v, char *buf, size_t len, size_t at, bool exact)
{
#define PUT(...) at += (size_t)snprintf(at < len ? buf + at : NULL, at < len ? len - at : 0, __VA_ARGS__)
    char num[3][32];
    switch (v->type) {
    case AUV_REAL:
        format_real(v->n, num[0], sizeof num[0], exact);
        PUT("%s", num[0]);
        break;
    case AUV_VECTOR:
        for (int i = 0; i < 3; i++) format_real(v->v[i], num[i], sizeof num[i], exact);
        PUT("[%s, %s, %s]", num[0], num[1], num[2]);
        break;
    case AUV_STRING:
        PUT("\"");
        for (const char *s = v->s; *s; s++) {
            if (*s == '"' || *s == '\\') PUT("\\%c", *s);
            else if (*s == '\n') PUT("\\n");
            else if (*s == '\t') PUT("\\t");
            else PUT("%c", *s);
        }
        PUT("\"");
        break;
    case AUV_LIST:
        PUT("{");
        for (size_t i = 0; i < v->count; i++) {
            if (i) PUT(", ");
            at = format_value(&v->items[i], buf, len, at, exact);
        }
        PUT("}");
        break;
    default: PUT("null"); break;
    }
#undef PUT
    return at;
}

int auv_config_format(const auv_config *cfg, const char *key, char *buf, size_t len)
{
    const entry *e = find(cfg, key);
    if (len) buf[0] = '\0';
    if (!e) return -1;
    size_t n = format_value(&e->val, buf, len, 0, false);
    if (len && n >= len) buf[len - 1] = '\0';
    return (int)n;
}

/* Closes a file written: 0, or -1 with errno when a write or the close failed. */
static int finish(FILE *f)
{
    if (ferror(f)) {
        int saved = errno;
        fclose(f);
        errno = saved ? saved : EIO;
        return -1;
    }
    return fclose(f) == 0 ? 0 : -1;
}

/* One entry, as "section.key = value" or, exact, as "  key = value;" inside its section. */
static int write_entry(FILE *f, const entry *e, bool exact)
{
    size_t n = format_value(&e->val, NULL, 0, 0, exact);
    char *text = malloc(n + 1);
    if (!text) {
        errno = ENOMEM;
        return -1;
    }
    format_value(&e->val, text, n + 1, 0, exact);
    if (exact) fprintf(f, "  %s = %s;\n", strchr(e->key, '.') + 1, text);
    else fprintf(f, "%s = %s\n", e->key, text);
    free(text);
    return 0;
}

static bool same_section(const char *a, const char *b)
{
    size_t n = (size_t)(strchr(a, '.') - a);
    return !strncmp(a, b, n) && b[n] == '.';
}

int auv_config_write(const auv_config *cfg, const char *path)
{
    FILE *f = fopen(path, "w");
    if (!f) return -1;
    fprintf(f, "# The evaluated configuration, from: %s\n", cfg->origin ? cfg->origin : "?");
    for (size_t i = 0; i < cfg->count; i++) {
        if (write_entry(f, &cfg->entries[i], false)) {
            fclose(f);
            return -1;
        }
    }
    return finish(f);
}

int auv_config_write_exact(const auv_config *cfg, const char *path)
{
    FILE *f = fopen(path, "w");
    if (!f) return -1;
    fprintf(f, "# The configuration as evaluated, every real exact (it reads back the same), from: %s\n",
            cfg->origin ? cfg->origin : "?");
    for (size_t i = 0; i < cfg->count; i++) {
        const char *key = cfg->entries[i].key;
        bool seen = false; /* this section written already, with every key of it */
        for (size_t j = 0; j < i && !seen; j++) seen = same_section(cfg->entries[j].key, key);
        if (seen || !strchr(key, '.')) continue;
        fprintf(f, "%.*s {\n", (int)(strchr(key, '.') - key), key);
        for (size_t j = i; j < cfg->count; j++) {
            if (same_section(key, cfg->entries[j].key) && write_entry(f, &cfg->entries[j], true)) {
                fclose(f);
                return -1;
            }
        }
        fprintf(f, "}\n");
    }
    return finish(f);
}
