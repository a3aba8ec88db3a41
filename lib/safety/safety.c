/* The safety inputs' decoder and its inverse: see safety.h. */
#include "safety/safety.h"

#include <math.h>

void auv_safety_defaults(auv_safety_config *s)
{
    *s = (auv_safety_config){
        .kill_input = 0,
        .mission_input = 1,
        .leak_input = 2,
        .kill_level = 0,
        .mission_level = 1,
        .leak_level = 1,
        .battery_channel = 14,
        .battery_scale = 4,
        .battery_warn = 14.4,
        .battery_surface = 13.6,
        .battery_hold = 1.0,
        .countdown = 5,
        .restart_on_rearm = false,
        .input_timeout = 0.5,
    };
}

static bool bit(int bits, int i) { return (bits >> i) & 1; }

void auv_safety_decode(const auv_safety_config *s, const auv_dac_in_t *in, auv_safety_inputs *out)
{
    out->known = in->connected;
    int bits = (uint16_t)in->digital_in;
    out->kill_pulled = bit(bits, s->kill_input) == (s->kill_level != 0);
    out->mission_on = bit(bits, s->mission_input) == (s->mission_level != 0);
    out->leak = bit(bits, s->leak_input) == (s->leak_level != 0);
    out->battery_voltage = NAN;
    if (in->connected && s->battery_channel >= 0 && s->battery_channel < in->n && isfinite(in->volts[s->battery_channel]))
        out->battery_voltage = in->volts[s->battery_channel] * s->battery_scale;
    if (!in->connected)
        out->kill_pulled = out->mission_on = out->leak = false;
}

int auv_safety_encode(const auv_safety_config *s, bool kill_pulled, bool mission_on, bool leak)
{
    int bits = 0;
    /* A level of 1 means the bit is set in that state, a level of 0 that it is set in the other. */
    if (kill_pulled == (s->kill_level != 0))
        bits |= 1 << s->kill_input;
    if (mission_on == (s->mission_level != 0))
        bits |= 1 << s->mission_input;
    if (leak == (s->leak_level != 0))
        bits |= 1 << s->leak_input;
    return bits;
}

double auv_safety_battery_input_volts(const auv_safety_config *s, double battery_volts)
{
    return battery_volts / s->battery_scale;
}
