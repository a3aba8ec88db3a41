/* Teledyne RDI PD0 ensembles: framing, decoding and encoding, as pure functions.
 *
 * Bytes in, records and a count of bytes consumed out (and the reverse); no I/O,
 * no globals. Framing (pd0_frame_find: find the 7F 7F header, check the length,
 * the data-type offsets and the checksum) is apart from decoding (pd0_decode: the
 * fixed leader, variable leader and bottom track of one framed ensemble).
 * Encoding (pd0_encode) writes the ensemble a Workhorse emits in bottom-track
 * mode; the simulator's DVL uses it, and the tests round-trip through both.
 * The byte layout is described in docs/protocols/pd0.md.
 */
#ifndef AUV_PD0_H
#define AUV_PD0_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "framing/framing.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The header's 2-byte count excludes the 2-byte checksum that follows it. */
#define PD0_MAX_ENSEMBLE (65535u + 2u)
/* More data types than this in one header is taken for a false sync. */
#define PD0_MAX_DATA_TYPES 64

/* Scans buf for the next ensemble (an auv_framing_fn). On AUV_FRAMING_OK the
 * ensemble is buf[start, start + length), checksum included. On
 * AUV_FRAMING_BAD_CHECKSUM and AUV_FRAMING_BAD_RECORD (7F 7F followed by an
 * impossible header: a false sync), consumed stops one byte past the
 * candidate's start, so a real ensemble that begins inside a corrupt one is
 * still found. */
auv_framing_result pd0_frame_find(const uint8_t *buf, size_t len);

/* The checksum PD0 carries: the sum of every byte before it, modulo 65536. */
uint16_t pd0_checksum(const uint8_t *buf, size_t len);

enum pd0_coord {
    PD0_COORD_BEAM = 0,
    PD0_COORD_INSTRUMENT = 1,
    PD0_COORD_SHIP = 2,
    PD0_COORD_EARTH = 3,
    PD0_COORD_UNKNOWN = -1, /* the fixed leader is too short to say */
};

/* Data type IDs (the first two bytes of each block). */
#define PD0_ID_FIXED_LEADER    0x0000u
#define PD0_ID_VARIABLE_LEADER 0x0080u
#define PD0_ID_BOTTOM_TRACK    0x0600u

/* Decoded velocity of "no data". */
#define PD0_NO_VELOCITY (-32768)

typedef struct {
    /* fixed leader */
    int n_beams;             /* 0 when the leader is too short */
    int coord;               /* enum pd0_coord, from the EX bits */
    bool looking_up;         /* system configuration bit 7 */
    bool convex;             /* beam pattern */
    double beam_angle_deg;   /* 15, 20, 30 (system configuration), 0 when other */
    bool three_beam_allowed; /* EX bit 1 */
    /* variable leader */
    bool has_variable_leader;
    uint32_t ensemble;       /* number with its MSB byte (MSB 0 when the leader stops before it) */
    bool has_attitude;       /* heading, pitch, roll present */
    double heading_deg, pitch_deg, roll_deg;
    bool has_temperature;
    double temperature_c;
    bool has_rtc;            /* the real-time clock (bytes 4-10) holds a valid date */
    int64_t rtc_utime;       /* that time, microseconds since 1970 (UTC; 2-digit year as 20yy) */
    /* bottom track */
    bool has_bottom_track;
    double bt_velocity_mps[4];  /* in the frame `coord` names; valid only where bt_valid */
    bool bt_valid[4];           /* false where the instrument sent -32768 ("no data") */
    double bt_range_m[4];       /* vertical range per beam; 0 where unknown */
    int n_data_types;           /* blocks in the ensemble, decoded or skipped */
    int n_skipped;              /* blocks of other types (profiles, vendor blocks) skipped */
} pd0_ensemble;

enum pd0_decode_status {
    PD0_DECODE_OK = 0,
    PD0_DECODE_TOO_SHORT = -1,  /* shorter than a header with its offsets and checksum */
    PD0_DECODE_BAD_OFFSET = -2, /* a data-type offset points outside the ensemble */
    PD0_DECODE_NO_FIXED = -3,   /* the first block is not a fixed leader */
};

/* Decodes one framed ensemble (as pd0_frame_find delimits it; the checksum is
 * not checked again). Fields a short block does not reach are flagged absent,
 * never read past the block. Returns enum pd0_decode_status. */
int pd0_decode(const uint8_t *ens, size_t len, pd0_ensemble *out);

/* A bottom-track solution exists: beam coordinates, three or more valid beams;
 * other frames, the three velocity components valid (a 3-beam solution leaves
 * only the error velocity out). */
bool pd0_bottom_lock(const pd0_ensemble *e);

const char *pd0_coord_name(int coord); /* "beam", "instrument", "ship", "earth" or "unknown" */

/* The DVL's velocity over ground in its own frame (x forward, beam 3 for an RDI;
 * y left; z up) from the bottom-track solution: the negative of the bottom's
 * velocity relative to the instrument. Beam coordinates use the beam angle and
 * pattern of the fixed leader, with a 3-beam solution when one beam is missing;
 * instrument coordinates are taken as ship coordinates (heading alignment 0);
 * earth coordinates are turned back by the compass heading. False without lock. */
bool pd0_velocity_over_ground(const pd0_ensemble *e, double v_dvl[3]);

/* The encoder's ensemble: header and three data types (fixed leader, variable
 * leader, bottom track) and the checksum. */
enum { PD0_ENCODED_BYTES = 6 + 3 * 2 + 59 + 65 + 81 + 2 };

/* What pd0_encode writes into one ensemble. */
typedef struct {
    uint32_t ensemble;        /* ensemble number, 24 bits: the MSB byte goes into the variable leader */
    int coord;                /* enum pd0_coord of the bottom-track velocities */
    bool looking_up;          /* transducer orientation flag in the system configuration */
    int beam_angle_deg;       /* 15, 20 or 30 */
    double heading_deg;       /* compass, [0, 360) */
    double pitch_deg, roll_deg;
    double temperature_c;
    double salinity_ppt;
    double sound_speed;       /* m/s */
    double transducer_depth;  /* metres */
    /* RTC of the ensemble */
    int year, month, day, hour, minute, second, hundredths;
    bool has_bottom_track;
    double bt_velocity[4];    /* m/s in the frame of coord (beam 4: error velocity outside beam coordinates) */
    bool bt_valid[4];         /* false: written as RDI's "no data" (-32768) */
    double bt_range[4];       /* metres along the vertical, 0 where the beam found no bottom */
} pd0_encode_input;

/* Writes one ensemble into out (at least PD0_ENCODED_BYTES). Returns the number
 * of bytes written, 0 when cap is too small. Values outside a field's range are
 * clamped to it. */
size_t pd0_encode(const pd0_encode_input *e, uint8_t *out, size_t cap);

#ifdef __cplusplus
}
#endif
#endif
