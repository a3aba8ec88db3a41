/* The DVL's own velocity over ground from a PD0 bottom track: the negative of
 * the bottom's velocity relative to the instrument, in the DVL frame (pd0.h). */
#include "pd0/pd0.h"

#include <math.h>
#include <stdbool.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define DEG (M_PI / 180.0)

/* Beam velocities to instrument X, Y, Z (RDI's transformation for a 4-beam Janus head). */
static bool beam_to_instrument(const pd0_ensemble *e, double xyz[3])
{
    double b[4];
    int missing = -1, n_valid = 0;
    for (int i = 0; i < 4; i++) {
        b[i] = e->bt_velocity_mps[i];
        if (e->bt_valid[i])
            n_valid++;
        else
            missing = i;
    }
    if (n_valid < 3 || !(e->beam_angle_deg > 0.0))
        return false;
    /* The 3-beam solution: the error velocity (b1 + b2 - b3 - b4) taken as zero. */
    if (n_valid == 3) {
        switch (missing) {
        case 0: b[0] = b[2] + b[3] - b[1]; break;
        case 1: b[1] = b[2] + b[3] - b[0]; break;
        case 2: b[2] = b[0] + b[1] - b[3]; break;
        default: b[3] = b[0] + b[1] - b[2]; break;
        }
    }
    double theta = e->beam_angle_deg * DEG;
    double c = e->convex ? 1.0 : -1.0;
    double a = 1.0 / (2.0 * sin(theta));
    double bb = 1.0 / (4.0 * cos(theta));
    xyz[0] = c * a * (b[0] - b[1]);
    xyz[1] = c * a * (b[3] - b[2]);
    xyz[2] = bb * (b[0] + b[1] + b[2] + b[3]);
    return true;
}

bool pd0_velocity_over_ground(const pd0_ensemble *e, double v[3])
{
    if (!pd0_bottom_lock(e))
        return false;
    double s[3]; /* the bottom's velocity: starboard, forward, up (or east, north, up) */
    if (e->coord == PD0_COORD_BEAM) {
        if (!beam_to_instrument(e, s))
            return false;
    } else {
        s[0] = e->bt_velocity_mps[0];
        s[1] = e->bt_velocity_mps[1];
        s[2] = e->bt_velocity_mps[2];
    }
    if (e->coord == PD0_COORD_EARTH) {
        if (!e->has_attitude)
            return false;
        /* East, north into the DVL's forward and left by its compass heading. */
        double h = e->heading_deg * DEG;
        double fwd = s[0] * sin(h) + s[1] * cos(h);
        double left = -s[0] * cos(h) + s[1] * sin(h);
        v[0] = -fwd;
        v[1] = -left;
        v[2] = -s[2];
        return true;
    }
    v[0] = -s[1];      /* forward */
    v[1] = s[0];       /* left = -starboard, negated once more for the vehicle's motion */
    v[2] = -s[2];
    return true;
}
