/* The module connection: see link.h. */
#include "link.h"

#include "clock/clock.h"
#include "framing/framing.h"
#include "log/log.h"

#include <errno.h>
#include <string.h>

#define JOURNAL_LABEL "dac"

/* A write as journaled: 'R' (registers) or 'C' (a coil), the address, the values; all big-endian. */
static void journal_write(dac_link *l, char kind, int addr, const uint16_t *values, int n)
{
    int saved = errno; /* the request's, for the report when it failed */
    uint8_t b[3 + 2 * (AUV_DAC_MAX_OUTPUTS + 1)];
    int len = 3;
    b[0] = (uint8_t)kind;
    auv_framing_put_u16be(b + 1, (unsigned)addr);
    for (int i = 0; i < n && i <= AUV_DAC_MAX_OUTPUTS; i++, len += 2)
        auv_framing_put_u16be(b + len, values[i]);
    if (l->proc)
        auv_proc_device_write(l->proc, JOURNAL_LABEL, b, (size_t)len);
    errno = saved;
}

static bool replaying(const dac_link *l) { return l->proc && auv_proc_replaying(l->proc); }

/* What the module did (a connection attempt's outcome, a write answered or not) is
 * an input like its registers: journaled live as a one-byte read, and replayed as
 * it was. `live` is the outcome live; in replay the journal's (`fallback` when it
 * has none). */
static uint8_t outcome(dac_link *l, const char *label, uint8_t live, uint8_t fallback)
{
    if (!l->proc)
        return live;
    if (!replaying(l)) {
        auv_proc_device_read(l->proc, label, &live, 1);
        return live;
    }
    uint8_t b;
    return auv_proc_replay_read(l->proc, label, &b, 1) == 1 ? b : fallback;
}

enum { LINK_NOT_DUE = 0, LINK_CONNECTED = 1, LINK_FAILED = 2 };
#define LINK_LABEL "dac.link"
#define ANSWER_LABEL "dac.answer"

void dac_link_init(dac_link *l)
{
    l->ctx = NULL;
    l->connected = false;
    auv_backoff_init(&l->retry, l->retry_min_us, l->retry_max_us);
    l->coils = 0;
    l->failing = false;
}

static void lost(dac_link *l, const char *what)
{
    /* The first failure is an error; the retries that follow are counted in the
     * heartbeat (link_errors) and logged at debug level, so a module that stays away
     * does not fill the error log. */
    const char *why = modbus_strerror(errno);
    int64_t delay = auv_backoff_failed(&l->retry, auv_clock_mono_us());
    auv_logf(l->failing ? AUV_LOG_DEBUG : AUV_LOG_ERROR, l->name, "%s failed: %s; reconnecting in %.1f s", what, why,
             (double)delay / 1e6);
    l->failing = true;
    if (l->errors)
        (*l->errors)++;
    dac_link_close(l);
}

void dac_link_close(dac_link *l)
{
    if (l->ctx) {
        modbus_close(l->ctx);
        modbus_free(l->ctx);
    }
    l->ctx = NULL;
    l->connected = false;
}

bool dac_link_poll(dac_link *l)
{
    if (l->connected)
        return true;
    if (replaying(l)) {
        uint8_t was = outcome(l, LINK_LABEL, 0, LINK_CONNECTED);
        if (was == LINK_NOT_DUE)
            return false;
        if (was == LINK_FAILED) {
            errno = ECONNREFUSED;
            lost(l, "connect (as in the run)");
            return false;
        }
    } else {
        if (!auv_backoff_due(&l->retry, auv_clock_mono_us())) {
            outcome(l, LINK_LABEL, LINK_NOT_DUE, 0);
            return false;
        }
        char err[400];
        l->ctx = auv_modbus_link_new(&l->addr, l->slave, l->timeout_us, err, sizeof err);
        if (!l->ctx) {
            outcome(l, LINK_LABEL, LINK_FAILED, 0);
            auv_error(l->name, "%s", err);
            l->retry.next_us = auv_clock_mono_us() + l->retry_max_us; /* a bad address: no quick retries */
            return false;
        }
        if (modbus_connect(l->ctx) == -1) {
            outcome(l, LINK_LABEL, LINK_FAILED, 0);
            lost(l, "connect");
            return false;
        }
        outcome(l, LINK_LABEL, LINK_CONNECTED, 0);
    }
    l->connected = true;
    /* Whatever the outputs held before (a previous run, or commands from
     * before the link was lost), the thrusters start from zero. */
    if (dac_link_zero_outputs(l))
        return false;
    for (int c = 0; c < l->map.n_coils; c++) {
        if (dac_link_write_coil(l, c, false))
            return false;
    }
    if (l->reconnects)
        (*l->reconnects)++;
    auv_backoff_reset(&l->retry);
    l->failing = false;
    auv_info("%s: connected, slave %d; every output set to zero", l->name, l->slave);
    return true;
}

int dac_link_write_outputs(dac_link *l, const uint16_t *regs)
{
    if (!l->connected)
        return -1;
    /* The module first, the journal after: nothing but the request between a command and the thrusters. */
    bool ok = replaying(l) ? true
                           : modbus_write_registers(l->ctx, l->map.ao_register, l->map.n_outputs, regs) ==
                                 l->map.n_outputs;
    journal_write(l, 'R', l->map.ao_register, regs, l->map.n_outputs);
    if (!outcome(l, ANSWER_LABEL, ok, 1)) {
        lost(l, "writing the analog outputs");
        return -1;
    }
    return 0;
}

int dac_link_zero_outputs(dac_link *l)
{
    uint16_t zero[AUV_DAC_MAX_OUTPUTS];
    for (int i = 0; i < l->map.n_outputs; i++)
        zero[i] = auv_dac_output_count(&l->map, 0.0);
    return dac_link_write_outputs(l, zero);
}

int dac_link_write_coil(dac_link *l, int coil, bool on)
{
    if (!l->connected)
        return -1;
    uint16_t v = on;
    bool ok = replaying(l) ? true : modbus_write_bit(l->ctx, coil, on ? 1 : 0) == 1;
    journal_write(l, 'C', coil, &v, 1);
    if (!outcome(l, ANSWER_LABEL, ok, 1)) {
        lost(l, "writing a digital output");
        return -1;
    }
    if (on)
        l->coils |= (uint8_t)(1u << coil);
    else
        l->coils &= (uint8_t)~(1u << coil);
    return 0;
}

static int read_inputs(dac_link *l, uint16_t *inputs, uint16_t *supply, uint16_t *discrete);
static int read_analog(dac_link *l, uint16_t *inputs, uint16_t *supply);

int dac_link_read_inputs(dac_link *l, uint16_t *inputs, uint16_t *supply, uint16_t *discrete)
{
    if (!l->connected)
        return -1;
    const auv_dac_map *m = &l->map;
    /* Journaled as the registers, the supply, then the discrete inputs' bits as one word. */
    size_t n_bytes = (size_t)(m->n_inputs + 2) * sizeof(uint16_t);
    uint16_t got[AUV_DAC_MAX_INPUTS + 2];
    if (replaying(l)) {
        /* What the module answered, as journaled; none: the read failed then. */
        if (auv_proc_replay_read(l->proc, JOURNAL_LABEL, got, sizeof got) != (long)n_bytes) {
            auv_warn(l->name, "the journal has no register read here (the module did not answer): link lost");
            dac_link_close(l);
            return -1;
        }
        memcpy(inputs, got, (size_t)m->n_inputs * sizeof *inputs);
        *supply = got[m->n_inputs];
        *discrete = got[m->n_inputs + 1];
        return 0;
    }
    if (read_inputs(l, inputs, supply, discrete))
        return -1;
    memcpy(got, inputs, (size_t)m->n_inputs * sizeof *inputs);
    got[m->n_inputs] = *supply;
    got[m->n_inputs + 1] = *discrete;
    if (l->proc)
        auv_proc_device_read(l->proc, JOURNAL_LABEL, got, n_bytes);
    return 0;
}

/* The discrete inputs (function 0x02) as bits, DIi at bit i. */
static int read_discrete(dac_link *l, uint16_t *discrete)
{
    const auv_dac_map *m = &l->map;
    *discrete = 0;
    if (m->n_discrete == 0)
        return 0;
    uint8_t bits[AUV_DAC_MAX_DISCRETE];
    if (modbus_read_input_bits(l->ctx, m->di_register, m->n_discrete, bits) != m->n_discrete) {
        lost(l, "reading the discrete inputs");
        return -1;
    }
    for (int i = 0; i < m->n_discrete; i++)
        if (bits[i])
            *discrete |= (uint16_t)(1u << i);
    return 0;
}

static int read_inputs(dac_link *l, uint16_t *inputs, uint16_t *supply, uint16_t *discrete)
{
    if (read_analog(l, inputs, supply))
        return -1;
    return read_discrete(l, discrete);
}

static int read_analog(dac_link *l, uint16_t *inputs, uint16_t *supply)
{
    const auv_dac_map *m = &l->map;
    /* One request when the supply register follows the inputs (the default
     * map), two otherwise. */
    if (m->supply_register == m->ai_register + m->n_inputs) {
        uint16_t all[AUV_DAC_MAX_INPUTS + 1];
        if (modbus_read_input_registers(l->ctx, m->ai_register, m->n_inputs + 1, all) != m->n_inputs + 1) {
            lost(l, "reading the analog inputs");
            return -1;
        }
        memcpy(inputs, all, (size_t)m->n_inputs * sizeof *inputs);
        *supply = all[m->n_inputs];
        return 0;
    }
    if (modbus_read_input_registers(l->ctx, m->ai_register, m->n_inputs, inputs) != m->n_inputs ||
        modbus_read_input_registers(l->ctx, m->supply_register, 1, supply) != 1) {
        lost(l, "reading the analog inputs");
        return -1;
    }
    return 0;
}
