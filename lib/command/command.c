/* Operator commands' authentication: HMAC-SHA256 (GLib's GHmac) and a counter. */
#include "command/command.h"

#include "framing/framing.h"
#include "log/log.h"

#include <errno.h>
#include <fcntl.h>
#include <glib.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define MAX_KEY_BYTES 4096
static const char TAG[] = "auv-command-1"; /* with its NUL */

struct auv_command_verifier {
    char *key_path, *counter_path;
    uint8_t key[MAX_KEY_BYTES];
    size_t key_len;
    char key_problem[256];
    int64_t last;
};

static char *expand_home(const char *path)
{
    if (!path || !*path) return NULL;
    if (path[0] == '~' && path[1] == '/') {
        const char *home = getenv("HOME");
        return g_strconcat(home ? home : "", path + 1, NULL);
    }
    return g_strdup(path);
}

/* Reads the key: the file's bytes less trailing white space, at least
 * AUV_COMMAND_MIN_KEY_BYTES, in a file only its owner may read. */
static bool load_key(auv_command_verifier *v)
{
    if (v->key_len) return true;
    if (!v->key_path) {
        snprintf(v->key_problem, sizeof v->key_problem, "no key: topside.key_file is not set");
        return false;
    }
    int fd = open(v->key_path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        snprintf(v->key_problem, sizeof v->key_problem, "no key: %s: %s", v->key_path, strerror(errno));
        return false;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || (st.st_mode & 077)) {
        snprintf(v->key_problem, sizeof v->key_problem,
                 "no key: %s is not a regular file only its owner can read (chmod 600)", v->key_path);
        close(fd);
        return false;
    }
    uint8_t buf[MAX_KEY_BYTES];
    ssize_t n = read(fd, buf, sizeof buf);
    close(fd);
    while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r' || buf[n - 1] == ' ' || buf[n - 1] == '\t')) n--;
    if (n < AUV_COMMAND_MIN_KEY_BYTES) {
        snprintf(v->key_problem, sizeof v->key_problem, "no key: %s holds fewer than %d bytes", v->key_path,
                 AUV_COMMAND_MIN_KEY_BYTES);
        return false;
    }
    memcpy(v->key, buf, (size_t)n);
    v->key_len = (size_t)n;
    v->key_problem[0] = 0;
    return true;
}

static void load_counter(auv_command_verifier *v)
{
    if (!v->counter_path) return;
    gchar *text = NULL;
    if (!g_file_get_contents(v->counter_path, &text, NULL, NULL)) return;
    char *end = NULL;
    long long c = strtoll(text, &end, 10);
    if (end != text && c > 0) v->last = c;
    g_free(text);
}

/* Written to a new file renamed over the old, so a crash leaves one or the other. */
static void save_counter(auv_command_verifier *v)
{
    if (!v->counter_path) return;
    char text[32];
    snprintf(text, sizeof text, "%" PRId64 "\n", v->last);
    GError *err = NULL;
    if (!g_file_set_contents(v->counter_path, text, -1, &err)) {
        auv_error(v->counter_path, "cannot keep the last command counter (%s): a restart of this process "
                                   "would accept older commands again", err->message);
        g_error_free(err);
    }
}

auv_command_verifier *auv_command_verifier_new(const char *key_path, const char *counter_path)
{
    auv_command_verifier *v = g_new0(auv_command_verifier, 1);
    v->key_path = expand_home(key_path);
    v->counter_path = expand_home(counter_path);
    load_key(v);
    load_counter(v);
    return v;
}

auv_command_verifier *auv_command_verifier_for(auv_proc *p)
{
    const char *key = auv_proc_string(p, "topside.key_file", NULL);
    /* A replay from the journal decides as the run did: its counter starts where the run's
     * did (from nothing kept) and is never written, or the run's own last command would make
     * every replayed one look like a replay attack. */
    char *counter = key && *key && !auv_proc_replaying(p) ? g_strdup_printf("%s.%s.counter", key, auv_proc_name(p))
                                                          : NULL;
    auv_command_verifier *v = auv_command_verifier_new(key, counter);
    g_free(counter);
    /* Not a warning: most runs have no console; each refused command is an error. */
    if (!v->key_len) auv_info("%s: commands from the console will be refused", v->key_problem);
    return v;
}

void auv_command_verifier_free(auv_command_verifier *v)
{
    if (!v) return;
    memset(v->key, 0, sizeof v->key);
    g_free(v->key_path);
    g_free(v->counter_path);
    g_free(v);
}

size_t auv_command_message(const auv_command_t *c, uint8_t *out, size_t len)
{
    const char *name = c->name ? c->name : "", *arg = c->argument ? c->argument : "";
    size_t nn = strlen(name), na = strlen(arg);
    size_t need = sizeof TAG + 8 + 4 + nn + 4 + na + 8;
    if (!out || len < need) return need;
    uint8_t *p = out;
    memcpy(p, TAG, sizeof TAG);
    p += sizeof TAG;
    auv_framing_put_u64be(p, (uint64_t)c->utime);
    p += 8;
    auv_framing_put_u32be(p, (uint32_t)nn);
    p += 4;
    memcpy(p, name, nn);
    p += nn;
    auv_framing_put_u32be(p, (uint32_t)na);
    p += 4;
    memcpy(p, arg, na);
    p += na;
    auv_framing_put_u64be(p, (uint64_t)c->counter);
    return need;
}

static void compute(const uint8_t *key, size_t key_len, const auv_command_t *c, uint8_t digest[32])
{
    size_t n = auv_command_message(c, NULL, 0);
    uint8_t *msg = g_malloc(n);
    auv_command_message(c, msg, n);
    GHmac *h = g_hmac_new(G_CHECKSUM_SHA256, key, key_len);
    g_hmac_update(h, msg, (gssize)n);
    gsize dlen = 32;
    g_hmac_get_digest(h, digest, &dlen);
    g_hmac_unref(h);
    g_free(msg);
}

void auv_command_sign(const uint8_t *key, size_t key_len, auv_command_t *c)
{
    compute(key, key_len, c, c->hmac);
}

auv_command_verdict auv_command_verify(auv_command_verifier *v, const auv_command_t *c, char *why, size_t len)
{
    if (!c->name || !c->argument) {
        snprintf(why, len, "a command without a name or argument");
        return AUV_COMMAND_MALFORMED;
    }
    if (!load_key(v)) {
        snprintf(why, len, "%s", v->key_problem);
        return AUV_COMMAND_NO_KEY;
    }
    uint8_t want[32];
    compute(v->key, v->key_len, c, want);
    uint8_t diff = 0; /* in constant time: how far a forgery matched says nothing */
    for (int i = 0; i < 32; i++) diff |= (uint8_t)(want[i] ^ c->hmac[i]);
    if (diff) {
        snprintf(why, len, "its HMAC is wrong (unauthenticated or altered)");
        return AUV_COMMAND_BAD_HMAC;
    }
    if (c->counter <= v->last) {
        snprintf(why, len, "counter %" PRId64 " is not above the last accepted %" PRId64 " (replayed)", c->counter,
                 v->last);
        return AUV_COMMAND_REPLAYED;
    }
    v->last = c->counter;
    save_counter(v);
    return AUV_COMMAND_OK;
}

bool auv_command_accept(auv_command_verifier *v, const auv_command_t *c)
{
    char why[320];
    if (auv_command_verify(v, c, why, sizeof why) == AUV_COMMAND_OK) return true;
    auv_error("COMMAND", "refused \"%.40s%s%.80s\" (counter %" PRId64 "): %s", c->name ? c->name : "?",
              c->argument && *c->argument ? " " : "", c->argument ? c->argument : "", c->counter, why);
    return false;
}

int64_t auv_command_last_counter(const auv_command_verifier *v)
{
    return v->last;
}
