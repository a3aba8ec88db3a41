/* The "dynamics" section of the configuration. Apart from dynamics.c so that
 * programs using only the model do not need the configuration library. */
#include "config/config.h"
#include "dynamics/dynamics.h"

#include <stdio.h>

int auv_dynamics_load(auv_dynamics_params *p, const struct auv_config *cfg, char *err, size_t errlen)
{
    auv_dynamics_defaults(p);
    auv_config_reader r;
    auv_config_reader_init(&r, cfg);
    p->mass = auv_config_read_real(&r, "dynamics.mass", p->mass);
    auv_config_read_reals(&r, "dynamics.added_mass", p->added_mass, 3, 3);
    p->inertia = auv_config_read_real(&r, "dynamics.inertia", p->inertia);
    p->added_inertia = auv_config_read_real(&r, "dynamics.added_inertia", p->added_inertia);
    auv_config_read_reals(&r, "dynamics.linear_drag", p->linear_drag, 4, 4);
    auv_config_read_reals(&r, "dynamics.quadratic_drag", p->quadratic_drag, 4, 4);
    p->buoyancy = auv_config_read_real(&r, "dynamics.buoyancy", p->buoyancy);
    p->surface_band = auv_config_read_real(&r, "dynamics.surface_band", p->surface_band);
    p->step = auv_config_read_real(&r, "dynamics.step", p->step);
    if (auv_config_reader_status(&r, err, errlen))
        return -1;
    char why[200];
    if (auv_dynamics_check(p, why, sizeof why)) {
        snprintf(err, errlen, "dynamics (%s): %s",
                 auv_config_where(cfg, "dynamics.mass") ? auv_config_where(cfg, "dynamics.mass") : "defaults", why);
        return -1;
    }
    return 0;
}
