/* The simulated DAC/ADC module: a Modbus TCP server (libmodbus) with the
 * register map of docs/protocols/dac.md. It takes the thruster voltages from
 * the analog outputs and the dropper from a coil, and serves the pressure
 * transducer's voltage, the battery and the supply voltage as analog inputs and the
 * kill switch, mission switch and leak sensor as discrete inputs. */
#ifndef AUV_SIM_DAC_SERVER_H
#define AUV_SIM_DAC_SERVER_H

#include <modbus/modbus.h>
#include <stdbool.h>
#include <stdint.h>

#include "config/config.h"
#include "dac/dac.h"
#include "noise.h"
#include "safety/safety.h"
#include "world.h"

enum { SIM_DAC_MAX_CLIENTS = 8 };

typedef struct {
    modbus_t *ctx;
    modbus_mapping_t *map;
    auv_dac_map layout;        /* the register map (dac section) */
    int listen_fd;
    int clients[SIM_DAC_MAX_CLIENTS];
    int port;
    char address[64];          /* tcp://127.0.0.1:PORT, as auv-dac's dac.device takes it */
    int pressure_channel;      /* depth.channel */
    double depth_a, depth_b;   /* depth = b * (volts - a) */
    double pressure_noise;     /* V */
    double supply_voltage, supply_noise; /* V */
    int dropper_output;        /* dropper.output */
    /* The safety inputs (docs/config/sim.md): simulated seconds since start, < 0 never. */
    auv_safety_config safety;
    double kill_at, kill_release_at, mission_switch_at, leak_at;
    double battery_start, battery_drain; /* V, V/s: the battery, which is also the supply bus */
    bool dropper_on;
    sim_noise *noise;
    uint64_t requests, bad_requests;
    bool down;                 /* fault injection: the server is stopped */
    bool returned;             /* it came back and has not been written to since */
} sim_dac;

/* previous_port: the port a simulator of the same run used before (0: none), taken
 * back when sim.modbus_port is 0 and it is free. */
int sim_dac_init(sim_dac *d, const auv_config *cfg, uint32_t seed, int previous_port, char *err, size_t errlen);
void sim_dac_free(sim_dac *d);
/* A connection is waiting on listen_fd: accepts it; returns its fd or -1. */
int sim_dac_accept(sim_dac *d);
/* Closes a client the caller cannot serve. */
void sim_dac_drop(sim_dac *d, int fd);
/* Serves one request from the client on fd. Returns 1 when it changed an
 * output (the caller applies them), 0 when not, -1 when the client has gone
 * (its fd is closed: stop watching it). */
int sim_dac_serve(sim_dac *d, int fd);
/* When the request waiting on a client's socket arrived, wall clock (the kernel's receive
 * timestamp, auv_clock_wall_us's clock), or -1 when it cannot say. */
int64_t sim_dac_arrival_wall_us(int fd);
/* Fault injection: stops listening and closes every client; the outputs go to
 * 0 V and the coils off (the caller applies them), as a module that is gone. The
 * caller stops watching the fds first. */
void sim_dac_stop(sim_dac *d);
/* Listens again on the same port: 0, or -1 with the reason in err (try later). */
int sim_dac_restart(sim_dac *d, char *err, size_t errlen);
/* Sets the inputs from the world: pressure from the vehicle's depth, the battery (on its
 * analog input and the supply register) and the kill switch, mission switch and leak
 * sensor (discrete inputs) at the world's time. */
void sim_dac_sample(sim_dac *d, const sim_world *w);
/* The analog outputs in volts, by channel (layout.n_outputs of them, at most AUV_DAC_MAX_OUTPUTS). */
void sim_dac_outputs(const sim_dac *d, double *volts);
/* The dropper output switched on since the last call (one marker each time). */
bool sim_dac_dropper_pulsed(sim_dac *d);

#endif
