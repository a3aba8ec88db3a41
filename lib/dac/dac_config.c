/* The register map's keys of the "dac" section. Apart from dac.c so that
 * programs using only the scaling do not need the configuration library. */
#include "config/config.h"
#include "dac/dac.h"


/* Whole numbers are read in this range; auv_dac_map_check says what the register map allows. */
#define MAX_WHOLE 1000000

int auv_dac_map_load(auv_dac_map *m, const struct auv_config *cfg, char *err, size_t errlen)
{
    auv_dac_map_defaults(m);
    auv_config_reader r;
    auv_config_reader_init(&r, cfg);
    m->ao_register = auv_config_read_int(&r, "dac.ao_register", m->ao_register, -MAX_WHOLE, MAX_WHOLE);
    m->n_outputs = auv_config_read_int(&r, "dac.outputs", m->n_outputs, -MAX_WHOLE, MAX_WHOLE);
    m->ao_volts_per_count = auv_config_read_real(&r, "dac.ao_volts_per_count", m->ao_volts_per_count);
    m->ao_min_volts = auv_config_read_real(&r, "dac.ao_min_volts", m->ao_min_volts);
    m->ao_max_volts = auv_config_read_real(&r, "dac.ao_max_volts", m->ao_max_volts);
    m->ai_register = auv_config_read_int(&r, "dac.ai_register", m->ai_register, -MAX_WHOLE, MAX_WHOLE);
    m->n_inputs = auv_config_read_int(&r, "dac.inputs", m->n_inputs, -MAX_WHOLE, MAX_WHOLE);
    m->ai_volts_per_count = auv_config_read_real(&r, "dac.ai_volts_per_count", m->ai_volts_per_count);
    m->supply_register = auv_config_read_int(&r, "dac.supply_register", m->supply_register, -MAX_WHOLE, MAX_WHOLE);
    m->supply_volts_per_count = auv_config_read_real(&r, "dac.supply_volts_per_count", m->supply_volts_per_count);
    m->n_coils = auv_config_read_int(&r, "dac.coils", m->n_coils, -MAX_WHOLE, MAX_WHOLE);
    m->di_register = auv_config_read_int(&r, "dac.di_register", m->di_register, -MAX_WHOLE, MAX_WHOLE);
    m->n_discrete = auv_config_read_int(&r, "dac.discrete_inputs", m->n_discrete, -MAX_WHOLE, MAX_WHOLE);
    if (auv_config_reader_status(&r, err, errlen))
        return -1;
    char why[200];
    if (auv_dac_map_check(m, why, sizeof why))
        return auv_config_section_error(cfg, "dac register map", "dac.device", why, err, errlen);
    return 0;
}
