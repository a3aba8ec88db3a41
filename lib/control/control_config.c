/* The controller's keys of the "propulsion" section, and the vehicle model of
 * the "dynamics" section. Apart from control.c so that programs using only the
 * law do not need the configuration library. */
#include "config/config.h"
#include "control/control.h"

#include <stdio.h>

int auv_control_load(auv_control_params *p, const struct auv_config *cfg, char *err, size_t errlen)
{
    auv_control_defaults(p);
    struct {
        const char *key;
        double *value;
    } keys[] = {
        {"propulsion.long_distance", &p->long_distance}, {"propulsion.short_distance", &p->short_distance},
        {"propulsion.big_turn", &p->big_turn},           {"propulsion.kp_heading", &p->kp_heading},
        {"propulsion.kp_depth", &p->kp_depth},           {"propulsion.cruise_speed", &p->cruise_speed},
        {"propulsion.ki_velocity", &p->ki_velocity},     {"propulsion.ki_depth", &p->ki_depth},
        {"propulsion.max_disturbance", &p->max_disturbance},
    };
    for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++) {
        if (auv_config_real(cfg, keys[i].key, *keys[i].value, keys[i].value) == AUV_CONFIG_TYPE) {
            snprintf(err, errlen, "%s", auv_config_error(cfg));
            return -1;
        }
    }
    /* Unless given, the gain that damps the final approach critically. */
    p->velocity_gain = p->short_distance > 0 ? 4 * p->cruise_speed / p->short_distance : 0;
    if (auv_config_real(cfg, "propulsion.velocity_gain", p->velocity_gain, &p->velocity_gain) == AUV_CONFIG_TYPE) {
        snprintf(err, errlen, "%s", auv_config_error(cfg));
        return -1;
    }
    if (auv_dynamics_load(&p->model, cfg, err, errlen))
        return -1;
    char why[200];
    if (auv_control_check(p, why, sizeof why)) {
        const char *where = auv_config_where(cfg, "propulsion.short_distance");
        snprintf(err, errlen, "propulsion (%s): %s", where ? where : "defaults", why);
        return -1;
    }
    return 0;
}
