/* Register scaling of the DAC module: docs/protocols/dac.md. */
#include "dac/dac.h"

#include <math.h>
#include <stdio.h>

void auv_dac_map_defaults(auv_dac_map *m)
{
    m->ao_register = 0;
    m->n_outputs = 8;
    m->ao_volts_per_count = 0.001;
    m->ao_min_volts = -10;
    m->ao_max_volts = 10;
    m->ai_register = 0;
    m->n_inputs = 16;
    m->ai_volts_per_count = 0.001;
    m->supply_register = 16;
    m->supply_volts_per_count = 0.01;
    m->n_coils = 8;
    m->di_register = 0;
    m->n_discrete = 8;
}

int auv_dac_map_check(const auv_dac_map *m, char *err, size_t errlen)
{
    if (m->n_outputs < 1 || m->n_outputs > AUV_DAC_MAX_OUTPUTS || m->n_inputs < 1 ||
        m->n_inputs > AUV_DAC_MAX_INPUTS || m->n_coils < 1 || m->n_coils > AUV_DAC_MAX_COILS || m->n_discrete < 0 ||
        m->n_discrete > AUV_DAC_MAX_DISCRETE) {
        snprintf(err, errlen,
                 "%d outputs, %d inputs, %d coils, %d discrete inputs: the limits are 1..%d, 1..%d, 1..%d, 0..%d",
                 m->n_outputs, m->n_inputs, m->n_coils, m->n_discrete, AUV_DAC_MAX_OUTPUTS, AUV_DAC_MAX_INPUTS,
                 AUV_DAC_MAX_COILS, AUV_DAC_MAX_DISCRETE);
        return -1;
    }
    if (m->di_register < 0 || m->di_register + m->n_discrete > 65536) {
        snprintf(err, errlen, "discrete input addresses must lie in 0..65535");
        return -1;
    }
    if (m->ao_register < 0 || m->ao_register + m->n_outputs > 65536 || m->ai_register < 0 ||
        m->ai_register + m->n_inputs > 65536 || m->supply_register < 0 || m->supply_register > 65535) {
        snprintf(err, errlen, "register addresses must lie in 0..65535");
        return -1;
    }
    if (m->supply_register >= m->ai_register && m->supply_register < m->ai_register + m->n_inputs) {
        snprintf(err, errlen, "supply_register %d lies among the analog inputs %d..%d", m->supply_register,
                 m->ai_register, m->ai_register + m->n_inputs - 1);
        return -1;
    }
    if (!(m->ao_volts_per_count > 0) || !(m->ai_volts_per_count > 0) || !(m->supply_volts_per_count > 0) ||
        !(m->ao_min_volts < m->ao_max_volts)) {
        snprintf(err, errlen, "scales must be positive and the output range not empty");
        return -1;
    }
    if (m->ao_max_volts / m->ao_volts_per_count > 32767 || m->ao_min_volts / m->ao_volts_per_count < -32768) {
        snprintf(err, errlen, "output range [%g, %g] V does not fit 16-bit registers at %g V per count",
                 m->ao_min_volts, m->ao_max_volts, m->ao_volts_per_count);
        return -1;
    }
    return 0;
}

static uint16_t signed_count(double volts, double per_count, double lo, double hi)
{
    if (!isfinite(volts))
        volts = isnan(volts) ? 0 : volts;
    volts = fmin(fmax(volts, lo), hi);
    double c = round(volts / per_count);
    c = fmin(fmax(c, -32768.0), 32767.0);
    return (uint16_t)(int16_t)c;
}

uint16_t auv_dac_output_count(const auv_dac_map *m, double volts)
{
    return signed_count(volts, m->ao_volts_per_count, m->ao_min_volts, m->ao_max_volts);
}

double auv_dac_output_volts(const auv_dac_map *m, uint16_t reg) { return (int16_t)reg * m->ao_volts_per_count; }

double auv_dac_input_volts(const auv_dac_map *m, uint16_t reg) { return (int16_t)reg * m->ai_volts_per_count; }

uint16_t auv_dac_input_count(const auv_dac_map *m, double volts)
{
    return signed_count(volts, m->ai_volts_per_count, -32768 * m->ai_volts_per_count, 32767 * m->ai_volts_per_count);
}

double auv_dac_supply_volts(const auv_dac_map *m, uint16_t reg) { return reg * m->supply_volts_per_count; }

uint16_t auv_dac_supply_count(const auv_dac_map *m, double volts)
{
    if (!(volts > 0))
        return 0;
    double c = round(volts / m->supply_volts_per_count);
    return (uint16_t)fmin(c, 65535.0);
}
