/* PD0 encoding: the ensemble a Workhorse emits in bottom-track mode (header, fixed
 * leader, variable leader, bottom track), the device side the simulator plays. Field
 * values not carried in pd0_encode_input are those of a 600 kHz Workhorse. */
#include "pd0/pd0.h"

#include <math.h>
#include <string.h>

enum { FIXED_BYTES = 59, VARIABLE_BYTES = 65, BT_BYTES = 81, N_TYPES = 3 };

/* Rounds x * scale into [lo, hi]; NaN becomes fallback. */
static long scaled(double x, double scale, long lo, long hi, long fallback)
{
    if (!isfinite(x)) return fallback;
    double v = round(x * scale);
    if (v < (double)lo) return lo;
    if (v > (double)hi) return hi;
    return (long)v;
}

static void fixed_leader(const pd0_encode_input *e, uint8_t *p)
{
    memset(p, 0, FIXED_BYTES);
    auv_framing_put_u16le(p + 0, 0x0000);
    p[2] = 16;                  /* CPU firmware version and revision of a Workhorse */
    p[3] = 30;
    /* System configuration LSB: 600 kHz (011), convex beams, transducer attached, bit 7 = up. */
    p[4] = (uint8_t)(0x03 | 0x08 | 0x40 | (e->looking_up ? 0x80 : 0));
    unsigned angle_code = e->beam_angle_deg == 15 ? 0 : e->beam_angle_deg == 30 ? 2 : 1;
    p[5] = (uint8_t)(0x40 | angle_code); /* 4-beam janus */
    p[6] = 0;                   /* real, not simulated data: the instrument's own flag */
    p[7] = 13;                  /* lag length */
    p[8] = 4;                   /* beams */
    p[9] = 0;                   /* no water-profile cells: bottom track only */
    auv_framing_put_u16le(p + 10, 1); /* pings per ensemble */
    auv_framing_put_u16le(p + 12, 50); /* depth cell length, cm */
    auv_framing_put_u16le(p + 14, 88); /* blank after transmit, cm */
    p[16] = 1;                  /* profiling mode */
    p[17] = 64;                 /* low correlation threshold */
    p[18] = 1;                  /* code repetitions */
    p[19] = 0;                  /* percent good minimum */
    auv_framing_put_u16le(p + 20, 2000); /* error velocity maximum, mm/s */
    p[22] = 0; p[23] = 0; p[24] = 12; /* time per ping: 0:00.12 */
    /* Coordinate transformation: frame in bits 3-4; tilts used, 3-beam solutions allowed. */
    p[25] = (uint8_t)(((unsigned)(e->coord & 3) << 3) | 0x04 | 0x02);
    auv_framing_put_u16le(p + 26, 0); /* heading alignment: the mounting is the vehicle configuration's business */
    auv_framing_put_u16le(p + 28, 0); /* heading bias */
    p[30] = 0x7d;               /* sensor source: sound speed, depth, heading, pitch, roll, temperature */
    p[31] = 0x3d;               /* sensors available */
    auv_framing_put_u16le(p + 32, 100); /* bin 1 distance, cm */
    auv_framing_put_u16le(p + 34, 50); /* transmit pulse length, cm */
    p[36] = 1; p[37] = 5;       /* reference layer average */
    p[38] = 50;                 /* false target threshold */
    auv_framing_put_u16le(p + 40, 0); /* transmit lag distance */
    /* 42-49 CPU board serial number, 50-51 bandwidth, 52 power, 54-57 serial number: zeros are valid */
    p[52] = 255;
    auv_framing_put_u32le(p + 54, 4242);
    p[58] = (uint8_t)e->beam_angle_deg;
}

static void variable_leader(const pd0_encode_input *e, uint8_t *p)
{
    memset(p, 0, VARIABLE_BYTES);
    auv_framing_put_u16le(p + 0, 0x0080);
    auv_framing_put_u16le(p + 2, e->ensemble & 0xffff);
    p[4] = (uint8_t)(e->year % 100);
    p[5] = (uint8_t)e->month;
    p[6] = (uint8_t)e->day;
    p[7] = (uint8_t)e->hour;
    p[8] = (uint8_t)e->minute;
    p[9] = (uint8_t)e->second;
    p[10] = (uint8_t)e->hundredths;
    p[11] = (uint8_t)((e->ensemble >> 16) & 0xff);
    auv_framing_put_u16le(p + 12, 0); /* built-in test: no errors */
    auv_framing_put_u16le(p + 14, (unsigned)scaled(e->sound_speed, 1, 1400, 1600, 1500));
    auv_framing_put_u16le(p + 16, (unsigned)scaled(e->transducer_depth, 10, 0, 65535, 0));
    double heading = fmod(e->heading_deg, 360.0);
    if (heading < 0) heading += 360.0;
    auv_framing_put_u16le(p + 18, (unsigned)scaled(heading, 100, 0, 35999, 0));
    auv_framing_put_u16le(p + 20, (unsigned)(uint16_t)(int16_t)scaled(e->pitch_deg, 100, -20000, 20000, 0));
    auv_framing_put_u16le(p + 22, (unsigned)(uint16_t)(int16_t)scaled(e->roll_deg, 100, -20000, 20000, 0));
    auv_framing_put_u16le(p + 24, (unsigned)scaled(e->salinity_ppt, 1, 0, 40, 0));
    auv_framing_put_u16le(p + 26, (unsigned)(uint16_t)(int16_t)scaled(e->temperature_c, 100, -500, 4000, 2000));
    /* 28-30 minimum pre-ping wait, 31-33 attitude deviations, 34-41 ADC, 42-45 error status: zero */
    /* pressure in decapascals: rho g h for fresh water, 1 m = 980.665 daPa */
    auv_framing_put_u32le(p + 48, (uint32_t)scaled(e->transducer_depth, 980.665, 0, 2147483647L, 0));
    p[57] = (uint8_t)(e->year / 100);
    p[58] = (uint8_t)(e->year % 100);
    p[59] = (uint8_t)e->month;
    p[60] = (uint8_t)e->day;
    p[61] = (uint8_t)e->hour;
    p[62] = (uint8_t)e->minute;
    p[63] = (uint8_t)e->second;
    p[64] = (uint8_t)e->hundredths;
}

static void bottom_track(const pd0_encode_input *e, uint8_t *p)
{
    memset(p, 0, BT_BYTES);
    auv_framing_put_u16le(p + 0, 0x0600);
    auv_framing_put_u16le(p + 2, 1); /* pings per ensemble */
    auv_framing_put_u16le(p + 4, 400); /* delay before reacquire */
    p[6] = 220;                 /* correlation minimum */
    p[7] = 30;                  /* evaluation amplitude minimum */
    p[8] = 0;                   /* percent good minimum */
    p[9] = 5;                   /* bottom-track mode */
    auv_framing_put_u16le(p + 10, 1000); /* error velocity maximum, mm/s */
    for (int i = 0; i < 4; i++) {
        long cm = scaled(e->bt_range[i], 100, 0, 0xffffffL, 0);
        bool valid = e->bt_valid[i] && isfinite(e->bt_velocity[i]);
        auv_framing_put_u16le(p + 16 + 2 * i, (unsigned)(cm & 0xffff));
        p[77 + i] = (uint8_t)((cm >> 16) & 0xff);
        long mm = valid ? scaled(e->bt_velocity[i], 1000, -32767, 32767, -32768) : -32768;
        auv_framing_put_u16le(p + 24 + 2 * i, (unsigned)(uint16_t)(int16_t)mm);
        p[32 + i] = valid ? 250 : 0;  /* correlation */
        p[36 + i] = valid ? 120 : 0;  /* evaluation amplitude */
        p[40 + i] = valid ? 100 : 0;  /* percent good */
        p[72 + i] = valid ? 150 : 40; /* RSSI */
    }
    auv_framing_put_u16le(p + 44, 20); /* reference layer: min, near, far (dm) */
    auv_framing_put_u16le(p + 46, 88);
    auv_framing_put_u16le(p + 48, 320);
    for (int i = 0; i < 4; i++) auv_framing_put_u16le(p + 50 + 2 * i, 0x8000); /* no reference-layer velocity */
    auv_framing_put_u16le(p + 70, 2000); /* maximum tracking depth, dm */
    p[76] = 1;                  /* gain: high */
}

size_t pd0_encode(const pd0_encode_input *e, uint8_t *out, size_t cap)
{
    size_t n_types = e->has_bottom_track ? N_TYPES : N_TYPES - 1;
    size_t header = 6 + 2 * n_types;
    size_t total = header + FIXED_BYTES + VARIABLE_BYTES + (e->has_bottom_track ? BT_BYTES : 0);
    if (cap < total + 2) return 0;
    out[0] = 0x7f;
    out[1] = 0x7f;
    auv_framing_put_u16le(out + 2, (unsigned)total); /* bytes in the ensemble, checksum excluded */
    out[4] = 0;
    out[5] = (uint8_t)n_types;
    size_t off = header;
    auv_framing_put_u16le(out + 6, (unsigned)off);
    fixed_leader(e, out + off);
    off += FIXED_BYTES;
    auv_framing_put_u16le(out + 8, (unsigned)off);
    variable_leader(e, out + off);
    off += VARIABLE_BYTES;
    if (e->has_bottom_track) {
        auv_framing_put_u16le(out + 10, (unsigned)off);
        bottom_track(e, out + off);
        off += BT_BYTES;
    }
    auv_framing_put_u16le(out + total, pd0_checksum(out, total));
    return total + 2;
}
