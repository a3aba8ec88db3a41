/* The thrusters from the "propulsion" section of the configuration. Kept apart
 * from thruster.cpp so that programs using only the math do not need the
 * configuration library. */
#include "config/config.h"
#include "thruster/thruster.h"

#include <cstdio>
#include <cstring>

namespace {

const char *const SEE = "docs/config/propulsion.md";

} // namespace

extern "C" int auv_thrusters_load(auv_thrusters *t, const auv_config *cfg, char *err, size_t errlen)
{
    std::memset(t, 0, sizeof *t);
    double channels[AUV_THRUSTER_MAX], inversions[AUV_THRUSTER_MAX], range[2] = {0, 0};
    auv_config_reader r;
    auv_config_reader_init(&r, cfg);
    static const char *const required[] = {
        "propulsion.channels", "propulsion.inversions", "propulsion.thruster_positions",
        "propulsion.thruster_directions", "propulsion.max_forward_thrust", "propulsion.max_reverse_thrust",
        "propulsion.thrust_model", "propulsion.voltage_range",
    };
    for (const char *key : required)
        if (!auv_config_require(&r, key, SEE))
            return auv_config_reader_status(&r, err, errlen);
    size_t n = auv_config_read_reals(&r, "propulsion.channels", channels, AUV_THRUSTER_MAX, 0);
    t->n = n;
    auv_config_read_reals(&r, "propulsion.inversions", inversions, AUV_THRUSTER_MAX, n);
    auv_config_read_vec3s(&r, "propulsion.thruster_positions", t->position, AUV_THRUSTER_MAX, n);
    auv_config_read_vec3s(&r, "propulsion.thruster_directions", t->direction, AUV_THRUSTER_MAX, n);
    t->max_forward = auv_config_read_real(&r, "propulsion.max_forward_thrust", 0);
    t->max_reverse = auv_config_read_real(&r, "propulsion.max_reverse_thrust", 0);
    auv_config_read_reals(&r, "propulsion.thrust_model", t->coef, 4, 4);
    auv_config_read_reals(&r, "propulsion.voltage_range", range, 2, 2);
    if (auv_config_reader_status(&r, err, errlen))
        return -1;
    for (size_t i = 0; i < n; i++) {
        if (!(channels[i] >= 0 && channels[i] < 1024) || channels[i] != (double)(int)channels[i]) {
            auv_config_reader_fail(&r, "propulsion.channels", "channels must be whole numbers from 0");
            return auv_config_reader_status(&r, err, errlen);
        }
        t->channel[i] = (int)channels[i];
        t->inverted[i] = inversions[i] != 0;
    }
    t->volts_min = range[0];
    t->volts_max = range[1];
    char why[400];
    if (auv_thrusters_init(t, why, sizeof why)) {
        std::snprintf(err, errlen, "propulsion (%s): %s",
                      auv_config_where(cfg, "propulsion.channels") ? auv_config_where(cfg, "propulsion.channels")
                                                                   : "configuration",
                      why);
        return -1;
    }
    return 0;
}
