/* The controller's keys of the "propulsion" section, and the vehicle model of
 * the "dynamics" section. Apart from control.c so that programs using only the
 * law do not need the configuration library. */
#include "config/config.h"
#include "control/control.h"


int auv_control_load(auv_control_params *p, const struct auv_config *cfg, char *err, size_t errlen)
{
    auv_control_defaults(p);
    auv_config_reader r;
    auv_config_reader_init(&r, cfg);
    p->long_distance = auv_config_read_real(&r, "propulsion.long_distance", p->long_distance);
    p->short_distance = auv_config_read_real(&r, "propulsion.short_distance", p->short_distance);
    p->big_turn = auv_config_read_real(&r, "propulsion.big_turn", p->big_turn);
    p->kp_heading = auv_config_read_real(&r, "propulsion.kp_heading", p->kp_heading);
    p->kp_depth = auv_config_read_real(&r, "propulsion.kp_depth", p->kp_depth);
    p->cruise_speed = auv_config_read_real(&r, "propulsion.cruise_speed", p->cruise_speed);
    p->ki_velocity = auv_config_read_real(&r, "propulsion.ki_velocity", p->ki_velocity);
    p->ki_depth = auv_config_read_real(&r, "propulsion.ki_depth", p->ki_depth);
    p->max_disturbance = auv_config_read_real(&r, "propulsion.max_disturbance", p->max_disturbance);
    /* Unless given, the gain that damps the final approach critically. */
    p->velocity_gain = p->short_distance > 0 ? 4 * p->cruise_speed / p->short_distance : 0;
    p->velocity_gain = auv_config_read_real(&r, "propulsion.velocity_gain", p->velocity_gain);
    if (auv_config_reader_status(&r, err, errlen))
        return -1;
    if (auv_dynamics_load(&p->model, cfg, err, errlen))
        return -1;
    char why[200];
    if (auv_control_check(p, why, sizeof why))
        return auv_config_section_error(cfg, "propulsion", "propulsion.short_distance", why, err, errlen);
    return 0;
}
