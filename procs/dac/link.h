/* The dac process's connection to the module: libmodbus requests that mark
 * the link lost on failure, and reconnection with a doubling backoff. On every
 * (re)connection the outputs are zeroed before anything else is written. */
#ifndef AUV_DAC_LINK_H
#define AUV_DAC_LINK_H

#include "dac/dac.h"
#include "modbus_link/modbus_link.h"

#include "backoff/backoff.h"
#include "proc/proc.h"

#include <stdbool.h>
#include <stdint.h>

typedef struct dac_link {
    auv_modbus_addr addr;
    char name[300];          /* the address as text, for logs */
    int slave;
    long timeout_us;         /* response timeout */
    int64_t retry_min_us, retry_max_us;
    auv_dac_map map;

    modbus_t *ctx;
    bool connected;
    auv_backoff retry;       /* when the next connection attempt is due (monotonic clock) */
    uint8_t coils;           /* the digital outputs as last written, bit i = DOi */
    bool failing;            /* failed since the last connection: retries are not errors again */

    int64_t *reconnects, *errors; /* heartbeat counters */
    /* The journal: every register read and write goes into it (auv_proc_device_read,
     * _write); a replay of it answers the reads from it and never opens the module,
     * which it takes as connected throughout. */
    auv_proc *proc;
} dac_link;

/* Ready to connect at the first dac_link_poll. */
void dac_link_init(dac_link *l);
/* Connects when disconnected and the backoff has passed; on success zeroes
 * every analog and digital output. True when connected afterwards. */
bool dac_link_poll(dac_link *l);
/* All analog output registers in one request. 0, or -1 (the link is then lost). */
int dac_link_write_outputs(dac_link *l, const uint16_t *regs);
int dac_link_zero_outputs(dac_link *l);
/* One digital output. */
int dac_link_write_coil(dac_link *l, int coil, bool on);
/* The analog inputs (n_inputs registers), the supply register and the discrete
 * inputs (n_discrete bits, DIi at bit i), in one read tick. */
int dac_link_read_inputs(dac_link *l, uint16_t *inputs, uint16_t *supply, uint16_t *discrete);
void dac_link_close(dac_link *l);

#endif
