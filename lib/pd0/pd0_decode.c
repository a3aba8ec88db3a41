/* PD0 decoding: fixed leader, variable leader and bottom track of one framed
 * ensemble; every other data type is skipped by its offset. */
#include "pd0/pd0.h"

#include <string.h>

static int s16le(const uint8_t *p)
{
    return (int)(int16_t)(uint16_t)auv_framing_u16le(p);
}

/* Fixed leader byte offsets. */
enum {
    FL_SYSCONFIG_LSB = 4, FL_SYSCONFIG_MSB = 5, FL_N_BEAMS = 8, FL_EX = 25,
};
/* Variable leader byte offsets. */
enum {
    VL_ENSEMBLE = 2, VL_RTC = 4, VL_ENSEMBLE_MSB = 11, VL_HEADING = 18, VL_PITCH = 20, VL_ROLL = 22,
    VL_TEMPERATURE = 26,
};
/* Bottom track byte offsets. */
enum { BT_RANGE = 16, BT_VELOCITY = 24, BT_RANGE_MSB = 77 };

static void decode_fixed(const uint8_t *b, size_t n, pd0_ensemble *e)
{
    if (n > FL_SYSCONFIG_MSB) {
        unsigned lsb = b[FL_SYSCONFIG_LSB], msb = b[FL_SYSCONFIG_MSB];
        e->convex = (lsb >> 3) & 1u;
        e->looking_up = (lsb >> 7) & 1u;
        static const double angles[4] = {15.0, 20.0, 30.0, 0.0};
        e->beam_angle_deg = angles[msb & 3u];
    }
    if (n > FL_N_BEAMS)
        e->n_beams = b[FL_N_BEAMS];
    if (n > FL_EX) {
        unsigned ex = b[FL_EX];
        e->coord = (int)((ex >> 3) & 3u);
        e->three_beam_allowed = (ex >> 1) & 1u;
    }
}

/* Days since 1970-01-01 of a civil date (proleptic Gregorian). */
static int64_t days_from_civil(int64_t y, unsigned m, unsigned d)
{
    y -= m <= 2;
    int64_t era = (y >= 0 ? y : y - 399) / 400;
    unsigned yoe = (unsigned)(y - era * 400);
    unsigned doy = (153 * (m + (m > 2 ? (unsigned)-3 : 9)) + 2) / 5 + d - 1;
    unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return era * 146097 + (int64_t)doe - 719468;
}

/* RTC: year (2 digits), month, day, hour, minute, second, hundredths. */
static void decode_rtc(const uint8_t *t, pd0_ensemble *e)
{
    unsigned y = t[0], mo = t[1], d = t[2], h = t[3], mi = t[4], s = t[5], hu = t[6];
    if (y > 99 || mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || s > 59 || hu > 99)
        return;
    int64_t days = days_from_civil(2000 + (int64_t)y, mo, d);
    e->rtc_utime = ((days * 24 + h) * 3600 + mi * 60 + s) * 1000000 + (int64_t)hu * 10000;
    e->has_rtc = true;
}

static void decode_variable(const uint8_t *b, size_t n, pd0_ensemble *e)
{
    e->has_variable_leader = true;
    if (n >= VL_ENSEMBLE + 2)
        e->ensemble = auv_framing_u16le(b + VL_ENSEMBLE);
    if (n > VL_ENSEMBLE_MSB) {
        e->ensemble |= (uint32_t)b[VL_ENSEMBLE_MSB] << 16;
        decode_rtc(b + VL_RTC, e);
    }
    if (n >= VL_ROLL + 2) {
        e->has_attitude = true;
        e->heading_deg = auv_framing_u16le(b + VL_HEADING) * 0.01;
        e->pitch_deg = s16le(b + VL_PITCH) * 0.01;
        e->roll_deg = s16le(b + VL_ROLL) * 0.01;
    }
    if (n >= VL_TEMPERATURE + 2) {
        e->has_temperature = true;
        e->temperature_c = s16le(b + VL_TEMPERATURE) * 0.01;
    }
}

static void decode_bottom(const uint8_t *b, size_t n, pd0_ensemble *e)
{
    if (n < BT_VELOCITY + 8)
        return; /* too short to hold velocities: as if absent */
    e->has_bottom_track = true;
    for (int i = 0; i < 4; i++) {
        uint32_t range_cm = auv_framing_u16le(b + BT_RANGE + 2 * i);
        if (n >= BT_RANGE_MSB + 4)
            range_cm |= (uint32_t)b[BT_RANGE_MSB + i] << 16;
        e->bt_range_m[i] = range_cm * 0.01;
        int v = s16le(b + BT_VELOCITY + 2 * i);
        e->bt_valid[i] = v != PD0_NO_VELOCITY;
        e->bt_velocity_mps[i] = e->bt_valid[i] ? v * 0.001 : 0.0;
    }
    /* Beam slots beyond the instrument's beams carry nothing. */
    if (e->coord == PD0_COORD_BEAM && e->n_beams > 0 && e->n_beams < 4)
        for (int i = e->n_beams; i < 4; i++) {
            e->bt_valid[i] = false;
            e->bt_velocity_mps[i] = 0.0;
        }
}

int pd0_decode(const uint8_t *ens, size_t len, pd0_ensemble *out)
{
    memset(out, 0, sizeof *out);
    out->coord = PD0_COORD_UNKNOWN;
    if (len < 8)
        return PD0_DECODE_TOO_SHORT;
    size_t nbytes = auv_framing_u16le(ens + 2);
    size_t ntypes = ens[5];
    if (nbytes + 2 > len || 6 + 2 * ntypes + 2 > nbytes)
        return PD0_DECODE_TOO_SHORT;
    if (ntypes == 0)
        return PD0_DECODE_NO_FIXED;
    out->n_data_types = (int)ntypes;
    size_t offs[256];
    for (size_t i = 0; i < ntypes; i++) {
        offs[i] = auv_framing_u16le(ens + 6 + 2 * i);
        if (offs[i] < 6 + 2 * ntypes || offs[i] + 2 > nbytes)
            return PD0_DECODE_BAD_OFFSET;
    }
    if (auv_framing_u16le(ens + offs[0]) != PD0_ID_FIXED_LEADER)
        return PD0_DECODE_NO_FIXED;
    /* The fixed leader first: the bottom track's meaning depends on it. */
    for (int pass = 0; pass < 2; pass++) {
        for (size_t i = 0; i < ntypes; i++) {
            /* A block ends where the next one (by offset) begins, or at the checksum. */
            size_t end = nbytes;
            for (size_t j = 0; j < ntypes; j++)
                if (offs[j] > offs[i] && offs[j] < end)
                    end = offs[j];
            const uint8_t *b = ens + offs[i];
            size_t n = end - offs[i];
            unsigned id = auv_framing_u16le(b);
            if (pass == 0) {
                if (id == PD0_ID_FIXED_LEADER && i == 0)
                    decode_fixed(b, n, out);
                continue;
            }
            if (id == PD0_ID_FIXED_LEADER && i == 0)
                continue;
            if (id == PD0_ID_VARIABLE_LEADER && !out->has_variable_leader)
                decode_variable(b, n, out);
            else if (id == PD0_ID_BOTTOM_TRACK && !out->has_bottom_track)
                decode_bottom(b, n, out);
            else
                out->n_skipped++;
        }
    }
    return PD0_DECODE_OK;
}

bool pd0_bottom_lock(const pd0_ensemble *e)
{
    if (!e->has_bottom_track)
        return false;
    if (e->coord == PD0_COORD_BEAM) {
        int valid = 0;
        for (int i = 0; i < 4; i++)
            valid += e->bt_valid[i];
        return valid >= 3;
    }
    if (e->coord == PD0_COORD_UNKNOWN)
        return false;
    return e->bt_valid[0] && e->bt_valid[1] && e->bt_valid[2];
}

const char *pd0_coord_name(int coord)
{
    switch (coord) {
    case PD0_COORD_BEAM: return "beam";
    case PD0_COORD_INSTRUMENT: return "instrument";
    case PD0_COORD_SHIP: return "ship";
    case PD0_COORD_EARTH: return "earth";
    default: return "unknown";
    }
}
