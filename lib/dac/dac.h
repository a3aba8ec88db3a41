/* The DAC/ADC module's Modbus register map (docs/protocols/dac.md): where the
 * analog outputs, analog inputs, supply voltage and digital outputs are, and
 * how their registers scale to volts. Shared by the dac process (the client)
 * and the simulator (which serves the same map).
 *
 *   holding registers ao_register ..+n_outputs  analog outputs, int16, ao_volts_per_count
 *   input registers   ai_register ..+n_inputs   analog inputs,  int16, ai_volts_per_count
 *   input register    supply_register           supply voltage, uint16, supply_volts_per_count
 *   coils             0 ..n_coils-1             digital outputs
 *   discrete inputs   di_register ..+n_discrete digital inputs DI0.. (function 0x02)
 */
#ifndef AUV_DAC_H
#define AUV_DAC_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define AUV_DAC_MAX_OUTPUTS 16
#define AUV_DAC_MAX_INPUTS 32
#define AUV_DAC_MAX_COILS 8 /* dac_in_t.digital_out holds them in 8 bits */
#define AUV_DAC_MAX_DISCRETE 16 /* dac_in_t.digital_in holds them in 16 bits */

typedef struct auv_dac_map {
    int ao_register;               /* first analog output holding register */
    int n_outputs;                 /* analog outputs */
    double ao_volts_per_count;     /* 0.001: one count is a millivolt */
    double ao_min_volts, ao_max_volts; /* the outputs' range: -10, 10 */
    int ai_register;               /* first analog input register */
    int n_inputs;
    double ai_volts_per_count;     /* 0.001 */
    int supply_register;           /* the supply voltage's input register */
    double supply_volts_per_count; /* 0.01 */
    int n_coils;                   /* digital outputs */
    int di_register;               /* first discrete input (function 0x02) */
    int n_discrete;                /* discrete inputs DI0..: 8 */
} auv_dac_map;

void auv_dac_map_defaults(auv_dac_map *m);
/* 0, or -1 with the problem in err (counts out of range, overlapping registers). */
int auv_dac_map_check(const auv_dac_map *m, char *err, size_t errlen);

/* Register value for an output voltage: clamped to the range, rounded, NaN is 0 V. */
uint16_t auv_dac_output_count(const auv_dac_map *m, double volts);
/* Volts of an analog output or input register (two's complement). */
double auv_dac_output_volts(const auv_dac_map *m, uint16_t reg);
double auv_dac_input_volts(const auv_dac_map *m, uint16_t reg);
/* Register value for an input voltage (the simulator's side), clamped. */
uint16_t auv_dac_input_count(const auv_dac_map *m, double volts);
/* The supply voltage's register and back. */
double auv_dac_supply_volts(const auv_dac_map *m, uint16_t reg);
uint16_t auv_dac_supply_count(const auv_dac_map *m, double volts);

struct auv_config;
/* The map's keys of the "dac" section, each defaulting as above. */
int auv_dac_map_load(auv_dac_map *m, const struct auv_config *cfg, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
