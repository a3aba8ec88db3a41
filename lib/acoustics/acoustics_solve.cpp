// The pinger's direction from pairwise arrival-time differences: a far-field
// plane wave, least squares over all pairs (Eigen).
#include "acoustics/acoustics.h"

#include <cmath>
#include <cstdarg>
#include <cstdio>

#include <Eigen/Dense>

namespace {

__attribute__((format(printf, 2, 3))) int fail(acoustics_solution *out, const char *fmt, ...)
{
    out->valid = false;
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(out->reason, sizeof out->reason, fmt, ap);
    va_end(ap);
    return -1;
}

}  // namespace

extern "C" int acoustics_solve(const acoustics_array *array, const acoustics_packet *p,
                               acoustics_solution *out)
{
    *out = acoustics_solution{};
    const double c = array->speed_of_sound;
    if (!(c > 0.0) || !std::isfinite(c))
        return fail(out, "speed of sound %g m/s is not a positive number", c);
    if (p->n_pairs < 2)
        return fail(out, "%d pairs: at least 2 are needed", p->n_pairs);
    const int m = p->n_pairs;
    Eigen::MatrixXd A(m, 3);
    Eigen::VectorXd y(m);
    for (int i = 0; i < m; i++) {
        if (p->a[i] >= array->n || p->b[i] >= array->n)
            return fail(out, "pair %d names a hydrophone the array does not have (%d configured)", i,
                        array->n);
        Eigen::Vector3d pa(array->position[p->a[i]]), pb(array->position[p->b[i]]);
        Eigen::Vector3d d = pb - pa;
        // Eigen's SVD is not defined on NaN or infinity (it may never converge).
        if (!d.allFinite() || !std::isfinite(p->tdoa_s[i]) || !std::isfinite(d.norm() / c))
            return fail(out, "pair %d: hydrophone positions or time difference not finite", i);
        // A plane wave from direction u reaches b earlier by (d . u) / c.
        A.row(i) = d.transpose();
        y(i) = -c * p->tdoa_s[i];
        // No direction gives a difference longer than the pair's spacing.
        double limit = d.norm() / c;
        if (std::fabs(p->tdoa_s[i]) > limit * (1.0 + array->max_norm_error) + array->max_residual_s)
            return fail(out, "a time difference of %g us exceeds the pair's spacing (%g us)",
                        p->tdoa_s[i] * 1e6, limit * 1e6);
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeFullV);
    // min(pairs, 3) values: two pairs give two.
    const Eigen::VectorXd s = svd.singularValues();
    if (!(s(0) > 0.0))
        return fail(out, "the pairs span no baseline");
    svd.setThreshold(1e-6);
    const int rank = static_cast<int>(svd.rank());
    if (rank < 2)
        return fail(out, "the pairs are collinear: no direction can be solved");
    Eigen::Vector3d u = svd.solve(y);
    if (rank == 2) {
        // A planar array sees only the in-plane part; the unit length gives the rest.
        Eigen::Vector3d normal = svd.matrixV().col(2);
        double in_plane = u.norm();
        if (in_plane > 1.0 + array->max_norm_error)
            return fail(out, "the in-plane component %g is longer than 1 (inconsistent)", in_plane);
        double out_of_plane = in_plane < 1.0 ? std::sqrt(1.0 - in_plane * in_plane) : 0.0;
        if (normal.z() > 0.0)
            normal = -normal;  // the normal pointing down
        u += (array->pinger_below ? 1.0 : -1.0) * out_of_plane * normal;
    } else {
        double norm = u.norm();
        if (std::fabs(norm - 1.0) > array->max_norm_error)
            return fail(out, "the fitted direction has length %g, not 1 (inconsistent)", norm);
    }
    u.normalize();
    Eigen::VectorXd r = A * u - y;
    out->residual_s = std::sqrt(r.squaredNorm() / m) / c;
    if (out->residual_s > array->max_residual_s)
        return fail(out, "the fit's RMS residual %g us exceeds %g us", out->residual_s * 1e6,
                    array->max_residual_s * 1e6);
    for (int k = 0; k < 3; k++)
        out->direction_vehicle[k] = u(k);
    out->bearing = std::atan2(u.y(), u.x());
    out->elevation = std::atan2(u.z(), std::hypot(u.x(), u.y()));
    out->valid = true;
    return 0;
}

extern "C" void acoustics_to_world(const double direction_vehicle[3], double heading,
                                   double world[3], double *world_bearing)
{
    double ch = std::cos(heading), sh = std::sin(heading);
    world[0] = ch * direction_vehicle[0] - sh * direction_vehicle[1];
    world[1] = sh * direction_vehicle[0] + ch * direction_vehicle[1];
    world[2] = direction_vehicle[2];
    *world_bearing = std::atan2(world[1], world[0]);
}
