/* Operator commands (COMMAND, auv_command_t): their authentication.
 *
 * The topside console signs each command with HMAC-SHA256 under a key both sides
 * read from a file (its path is topside.key_file in the configuration, outside the
 * repository), over auv_command_message()'s bytes: the fields, each length-prefixed,
 * behind a version tag. The counter must be strictly above the last counter this
 * verifier accepted, so a recorded command played again is refused; the last
 * accepted counter is kept in a file beside the key (one per process), so a
 * restarted process does not accept old commands again. See SECURITY.md.
 *
 * Every process that acts on a command makes one verifier and calls
 * auv_command_accept() on each COMMAND it hears: it says whether to obey, and
 * logs each refusal (what and why) to the error log. */
#ifndef AUV_COMMAND_H
#define AUV_COMMAND_H

#include "proc/proc.h"

#include <auv_command_t.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define AUV_COMMAND_HMAC_BYTES 32
#define AUV_COMMAND_MIN_KEY_BYTES 16

typedef enum {
    AUV_COMMAND_OK = 0,
    AUV_COMMAND_NO_KEY,       /* no key configured, or its file is unreadable, too short or open to others */
    AUV_COMMAND_MALFORMED,    /* a field missing (NULL name) */
    AUV_COMMAND_BAD_HMAC,     /* unauthenticated or altered */
    AUV_COMMAND_REPLAYED,     /* counter not above the last accepted */
} auv_command_verdict;

typedef struct auv_command_verifier auv_command_verifier;

/* key_path: the key file ("~/" is the home directory); NULL or "" means no key, and
 * every command is refused. counter_path: where the last accepted counter is kept
 * (NULL: in memory only). The key is read now and, while it cannot be, again at each
 * command. Never NULL. */
auv_command_verifier *auv_command_verifier_new(const char *key_path, const char *counter_path);
/* The verifier of process p: key from topside.key_file, the counter kept in
 * "<key file>.<process name>.counter". */
auv_command_verifier *auv_command_verifier_for(auv_proc *p);
void auv_command_verifier_free(auv_command_verifier *v);

/* The verdict on c, with the reason in why when it is refused. On AUV_COMMAND_OK the
 * counter is recorded as the last accepted. */
auv_command_verdict auv_command_verify(auv_command_verifier *v, const auv_command_t *c, char *why, size_t len);
/* auv_command_verify, logging a refusal to the error log; true: obey c. */
bool auv_command_accept(auv_command_verifier *v, const auv_command_t *c);
/* The last counter accepted (0 when none). */
int64_t auv_command_last_counter(const auv_command_verifier *v);

/* The bytes the HMAC covers: "auv-command-1\0", utime (8 bytes, big-endian), the
 * name's and the argument's lengths (4 bytes each, big-endian) each before its
 * bytes, counter (8 bytes, big-endian). Returns the length needed; writes at most
 * len bytes. */
size_t auv_command_message(const auv_command_t *c, uint8_t *out, size_t len);
/* Fills c->hmac from the key (for tests and tools; the console signs in Python). */
void auv_command_sign(const uint8_t *key, size_t key_len, auv_command_t *c);

#ifdef __cplusplus
}
#endif
#endif
