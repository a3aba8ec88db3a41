// The bin detector's parameters: defaults and access by name.
#include <cstddef>
#include <cstring>

#include "vision/vision.h"

namespace {

enum Kind { REAL, INT };
struct Field {
    const char *name;
    Kind kind;
    size_t offset;
};

#define REAL_FIELD(f) {#f, REAL, offsetof(auv_bin_params, f)}
const Field fields[] = {
    REAL_FIELD(scale),         REAL_FIELD(clahe_clip),    REAL_FIELD(clahe_tiles),   REAL_FIELD(smooth),        REAL_FIELD(edge_k),        REAL_FIELD(min_area),
    REAL_FIELD(max_area),      {"rays", INT, offsetof(auv_bin_params, rays)},
    REAL_FIELD(max_band),      REAL_FIELD(min_beyond),    REAL_FIELD(half_level),      REAL_FIELD(merge_px),     REAL_FIELD(min_coverage), REAL_FIELD(coverage_corner_px),
    REAL_FIELD(min_angle_deg), REAL_FIELD(max_angle_deg), REAL_FIELD(min_aspect),
    REAL_FIELD(max_aspect),    REAL_FIELD(min_contrast),  REAL_FIELD(min_border_step), REAL_FIELD(min_border_symmetry), REAL_FIELD(symmetry_reach), REAL_FIELD(min_colour_excess), REAL_FIELD(max_peak_bands), REAL_FIELD(max_band_grout), REAL_FIELD(min_floor_grout), REAL_FIELD(border_profiles), REAL_FIELD(max_dark_ratio), REAL_FIELD(haze_dark_ratio), REAL_FIELD(haze_low), REAL_FIELD(ridge_px), REAL_FIELD(ridge_step), REAL_FIELD(coarse_veil), REAL_FIELD(coarse_min_colour),
    REAL_FIELD(min_fill),      REAL_FIELD(min_cut_score), REAL_FIELD(bin_length),    REAL_FIELD(bin_width),
    REAL_FIELD(bin_border),
};
#undef REAL_FIELD

const Field *find(const char *name)
{
    for (const Field &f : fields)
        if (name && strcmp(f.name, name) == 0) return &f;
    return nullptr;
}

}  // namespace

extern "C" {

void auv_bin_params_default(auv_bin_params *p)
{
    *p = auv_bin_params{};
    p->scale = 0.5;
    p->clahe_clip = 5.0;
    p->clahe_tiles = 4;
    p->smooth = 0;
    p->edge_k = 1.0;
    p->min_area = 1500;
    p->max_area = 0.5;
    p->rays = 72;
    p->max_band = 12;
    p->min_beyond = 40;
    p->half_level = 1;
    p->merge_px = 3.0;
    p->min_coverage = 0.75;
    p->coverage_corner_px = 16;
    p->min_angle_deg = 70;
    p->max_angle_deg = 110;
    p->min_aspect = 1.3;
    p->max_aspect = 2.2;
    p->min_contrast = 40;
    p->min_border_step = 8;
    p->min_border_symmetry = 0.03;
    p->symmetry_reach = 1;
    p->min_colour_excess = 0.06;
    p->max_band_grout = 0.85;
    p->max_peak_bands = 1.1;
    p->min_floor_grout = 3;
    p->border_profiles = 2;
    p->max_dark_ratio = 0.6;
    p->haze_dark_ratio = 0.7;
    p->haze_low = 0.65;
    p->ridge_px = 10;
    p->ridge_step = 12;
    p->coarse_veil = 0.65;
    p->coarse_min_colour = 0.03;
    p->min_fill = 0.6;
    p->min_cut_score = 0.6;
    p->bin_length = 0.91;
    p->bin_width = 0.61;
    p->bin_border = 0.08;
}

int auv_bin_params_set(auv_bin_params *p, const char *name, double value)
{
    const Field *f = find(name);
    if (!f) return -1;
    char *base = reinterpret_cast<char *>(p) + f->offset;
    if (f->kind == INT) {
        int v = int(value);
        memcpy(base, &v, sizeof v);
    } else {
        memcpy(base, &value, sizeof value);
    }
    return 0;
}

bool auv_bin_params_get(const auv_bin_params *p, const char *name, double *value)
{
    const Field *f = find(name);
    if (!f) return false;
    const char *base = reinterpret_cast<const char *>(p) + f->offset;
    if (f->kind == INT) {
        int v;
        memcpy(&v, base, sizeof v);
        *value = v;
    } else {
        memcpy(value, base, sizeof *value);
    }
    return true;
}

const char *auv_bin_params_name(size_t i)
{
    return i < sizeof fields / sizeof fields[0] ? fields[i].name : nullptr;
}

}  // extern "C"
