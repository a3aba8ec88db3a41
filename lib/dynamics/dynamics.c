/* Rigid-body vehicle model: equations in dynamics.h. */
#include "dynamics/dynamics.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void auv_dynamics_defaults(auv_dynamics_params *p)
{
    memset(p, 0, sizeof *p);
    p->mass = 30.0;
    p->added_mass[0] = 3.0;
    p->added_mass[1] = 15.0;
    p->added_mass[2] = 18.0;
    p->inertia = 1.6;
    p->added_inertia = 0.6;
    p->linear_drag[0] = 8.0;
    p->linear_drag[1] = 20.0;
    p->linear_drag[2] = 25.0;
    p->linear_drag[3] = 2.0;
    p->quadratic_drag[0] = 22.0;
    p->quadratic_drag[1] = 60.0;
    p->quadratic_drag[2] = 70.0;
    p->quadratic_drag[3] = 3.0;
    p->buoyancy = 2.0;
    p->surface_band = 0.25;
    p->step = 0.005;
}

int auv_dynamics_check(const auv_dynamics_params *p, char *err, size_t errlen)
{
    double all[] = {p->mass,
                    p->added_mass[0],
                    p->added_mass[1],
                    p->added_mass[2],
                    p->inertia,
                    p->added_inertia,
                    p->linear_drag[0],
                    p->linear_drag[1],
                    p->linear_drag[2],
                    p->linear_drag[3],
                    p->quadratic_drag[0],
                    p->quadratic_drag[1],
                    p->quadratic_drag[2],
                    p->quadratic_drag[3],
                    p->buoyancy,
                    p->surface_band,
                    p->step};
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++) {
        if (!isfinite(all[i])) {
            snprintf(err, errlen, "dynamics parameter %zu (in the order of dynamics.h) is not a number", i);
            return -1;
        }
    }
    if (!(p->mass > 0) || !(p->inertia > 0)) {
        snprintf(err, errlen, "mass (%g kg) and inertia (%g kg m^2) must be positive", p->mass, p->inertia);
        return -1;
    }
    for (int i = 0; i < 3; i++) {
        if (!(p->mass + p->added_mass[i] > 0)) {
            snprintf(err, errlen, "mass plus added_mass[%d] must be positive", i);
            return -1;
        }
    }
    if (!(p->inertia + p->added_inertia > 0)) {
        snprintf(err, errlen, "inertia plus added_inertia must be positive");
        return -1;
    }
    for (int i = 0; i < 4; i++) {
        if (p->linear_drag[i] < 0 || p->quadratic_drag[i] < 0) {
            snprintf(err, errlen, "drag coefficients must not be negative (axis %d)", i);
            return -1;
        }
    }
    if (!(p->step > 0 && p->step <= 0.1) || !(p->surface_band > 0)) {
        snprintf(err, errlen, "step (%g s) must be in (0, 0.1] and surface_band (%g m) positive", p->step,
                 p->surface_band);
        return -1;
    }
    return 0;
}

double auv_dynamics_wrap_angle(double a)
{
    if (!isfinite(a))
        return 0;
    a = fmod(a, 2 * M_PI);
    if (a <= -M_PI)
        a += 2 * M_PI;
    else if (a > M_PI)
        a -= 2 * M_PI;
    return a;
}

/* Net buoyancy at height z: `buoyancy` when submerged; above the surface the
 * displaced volume shrinks linearly over the hull's height (surface_band),
 * down to the whole weight pulling when out of the water. A slightly buoyant
 * vehicle floats with a sliver of its hull above the surface. */
static double buoyancy_at(const auv_dynamics_params *p, double z)
{
    if (z <= 0)
        return p->buoyancy;
    double weight = p->mass * 9.81;
    double out = z >= p->surface_band ? 1.0 : z / p->surface_band;
    return p->buoyancy - (weight + p->buoyancy) * out;
}

/* The forces other than the wrench (Coriolis, drag, buoyancy), per axis. */
static void passive_forces(const auv_dynamics_params *p, const auv_body_state *s, double f[4])
{
    double mu = p->mass + p->added_mass[0], mv = p->mass + p->added_mass[1];
    double u = s->nu[0], v = s->nu[1], w = s->nu[2], r = s->nu[3];
    /* The velocity through the water, for the drag: over ground less the current. */
    double c = cos(s->heading), sn = sin(s->heading);
    double ur = u - (c * s->current[0] + sn * s->current[1]);
    double vr = v - (-sn * s->current[0] + c * s->current[1]);
    double wr = w - s->current[2];
    f[0] = mv * v * r - (p->linear_drag[0] + p->quadratic_drag[0] * fabs(ur)) * ur;
    f[1] = -mu * u * r - (p->linear_drag[1] + p->quadratic_drag[1] * fabs(vr)) * vr;
    f[2] = buoyancy_at(p, s->position[2]) - (p->linear_drag[2] + p->quadratic_drag[2] * fabs(wr)) * wr;
    f[3] = -(mv - mu) * u * v - (p->linear_drag[3] + p->quadratic_drag[3] * fabs(r)) * r;
}

static void inertias(const auv_dynamics_params *p, double m[4])
{
    for (int i = 0; i < 3; i++)
        m[i] = p->mass + p->added_mass[i];
    m[3] = p->inertia + p->added_inertia;
}

void auv_dynamics_accel(const auv_dynamics_params *p, const auv_body_state *s, const double wrench[4],
                        double accel[4])
{
    double f[4], m[4];
    passive_forces(p, s, f);
    inertias(p, m);
    for (int i = 0; i < 4; i++)
        accel[i] = (wrench[i] + f[i]) / m[i];
}

void auv_dynamics_wrench_for(const auv_dynamics_params *p, const auv_body_state *s, const double accel[4],
                             double wrench[4])
{
    double f[4], m[4];
    passive_forces(p, s, f);
    inertias(p, m);
    for (int i = 0; i < 4; i++)
        wrench[i] = m[i] * accel[i] - f[i];
}

void auv_dynamics_world_velocity(const auv_body_state *s, double v[3])
{
    double c = cos(s->heading), sn = sin(s->heading);
    v[0] = c * s->nu[0] - sn * s->nu[1];
    v[1] = sn * s->nu[0] + c * s->nu[1];
    v[2] = s->nu[2];
}

/* d/dt of (x, y, z, heading, u, v, w, r). */
static void derivative(const auv_dynamics_params *p, const auv_body_state *s, const double wrench[4], double d[8])
{
    double vw[3], acc[4];
    auv_dynamics_world_velocity(s, vw);
    auv_dynamics_accel(p, s, wrench, acc);
    d[0] = vw[0];
    d[1] = vw[1];
    d[2] = vw[2];
    d[3] = s->nu[3];
    for (int i = 0; i < 4; i++)
        d[4 + i] = acc[i];
}

static void offset(const auv_body_state *s, const double d[8], double h, auv_body_state *out)
{
    for (int i = 0; i < 3; i++)
        out->position[i] = s->position[i] + h * d[i];
    out->heading = s->heading + h * d[3];
    for (int i = 0; i < 4; i++)
        out->nu[i] = s->nu[i] + h * d[4 + i];
    memcpy(out->current, s->current, sizeof out->current); /* held over a step */
}

void auv_dynamics_step(const auv_dynamics_params *p, auv_body_state *s, const double wrench[4], double h)
{
    double w[4];
    for (int i = 0; i < 4; i++)
        w[i] = isfinite(wrench[i]) ? wrench[i] : 0;
    double k1[8], k2[8], k3[8], k4[8];
    auv_body_state tmp;
    derivative(p, s, w, k1);
    offset(s, k1, h / 2, &tmp);
    derivative(p, &tmp, w, k2);
    offset(s, k2, h / 2, &tmp);
    derivative(p, &tmp, w, k3);
    offset(s, k3, h, &tmp);
    derivative(p, &tmp, w, k4);
    double d[8];
    for (int i = 0; i < 8; i++)
        d[i] = (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) / 6;
    offset(s, d, h, s);
    s->heading = auv_dynamics_wrap_angle(s->heading);
}

void auv_dynamics_advance(const auv_dynamics_params *p, auv_body_state *s, const double wrench[4], double seconds)
{
    if (!(seconds > 0) || !isfinite(seconds))
        return;
    double left = seconds;
    while (left > 1e-12) {
        double h = left < p->step ? left : p->step;
        auv_dynamics_step(p, s, wrench, h);
        left -= h;
    }
}
