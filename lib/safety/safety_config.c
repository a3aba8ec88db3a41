/* The `safety` section (docs/config/safety.md). */
#include "config/config.h"
#include "safety/safety.h"

#include <stdio.h>

int auv_safety_load(auv_safety_config *s, const struct auv_config *cfg, int n_discrete, int n_inputs, char *err,
                    size_t errlen)
{
    auv_safety_defaults(s);
    auv_config_reader r;
    auv_config_reader_init(&r, cfg);
    int last_di = n_discrete > 0 ? n_discrete - 1 : 0;
    s->kill_input = auv_config_read_int(&r, "safety.kill_input", s->kill_input, 0, last_di);
    s->mission_input = auv_config_read_int(&r, "safety.mission_input", s->mission_input, 0, last_di);
    s->leak_input = auv_config_read_int(&r, "safety.leak_input", s->leak_input, 0, last_di);
    s->kill_level = auv_config_read_int(&r, "safety.kill_level", s->kill_level, 0, 1);
    s->mission_level = auv_config_read_int(&r, "safety.mission_level", s->mission_level, 0, 1);
    s->leak_level = auv_config_read_int(&r, "safety.leak_level", s->leak_level, 0, 1);
    s->battery_channel = auv_config_read_int(&r, "safety.battery_channel", s->battery_channel, 0, n_inputs - 1);
    s->battery_scale = auv_config_read_positive(&r, "safety.battery_scale", s->battery_scale);
    s->battery_warn = auv_config_read_real_in(&r, "safety.battery_warn", s->battery_warn, 0, 1000);
    s->battery_surface = auv_config_read_real_in(&r, "safety.battery_surface", s->battery_surface, 0, 1000);
    s->battery_hold = auv_config_read_real_in(&r, "safety.battery_hold", s->battery_hold, 0, 600);
    s->countdown = auv_config_read_real_in(&r, "safety.countdown", s->countdown, 0, 3600);
    s->restart_on_rearm = auv_config_read_bool(&r, "safety.restart_on_rearm", s->restart_on_rearm);
    s->input_timeout = auv_config_read_real_in(&r, "safety.input_timeout", s->input_timeout, 0.05, 10);
    if (s->battery_surface > s->battery_warn)
        auv_config_reader_fail(&r, "safety.battery_surface", "%g V is above battery_warn (%g V): the warning "
                               "must come first", s->battery_surface, s->battery_warn);
    if (s->kill_input == s->mission_input || s->kill_input == s->leak_input || s->mission_input == s->leak_input)
        auv_config_reader_fail(&r, "safety.kill_input", "the kill switch, mission switch and leak sensor need "
                               "discrete inputs of their own (%d, %d, %d)", s->kill_input, s->mission_input,
                               s->leak_input);
    return auv_config_reader_status(&r, err, errlen);
}
