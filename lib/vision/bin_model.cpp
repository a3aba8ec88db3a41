// The bin model both detectors check their candidates against.
#include "vision/bin_model.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace auv {
namespace vision {

namespace {

double norm(cv::Point2d v)
{
    return std::hypot(v.x, v.y);
}

cv::Point2d unit(cv::Point2d v)
{
    double n = norm(v);
    return n > 0 ? v / n : cv::Point2d(1, 0);
}

// Crossing of the lines a0-a1 and b0-b1 (false when parallel).
bool crossing(cv::Point2d a0, cv::Point2d a1, cv::Point2d b0, cv::Point2d b1, cv::Point2d *out)
{
    cv::Point2d r = a1 - a0, s = b1 - b0;
    double den = r.cross(s);
    if (std::fabs(den) < 1e-12) return false;
    double t = (b0 - a0).cross(s) / den;
    *out = a0 + t * r;
    return true;
}

// Mean and median grey level at the given points, those outside the image
// left out; false when fewer than half of them fall inside.
bool level_at(const cv::Mat &grey, const std::vector<cv::Point2d> &pts, double *mean,
              double *median)
{
    uint8_t v[64];
    int n = 0;
    double sum = 0;
    for (const cv::Point2d &p : pts) {
        int x = int(std::lround(p.x)), y = int(std::lround(p.y));
        if (x < 0 || y < 0 || x >= grey.cols || y >= grey.rows || n == 64) continue;
        v[n++] = grey.at<uint8_t>(y, x);
        sum += v[n - 1];
    }
    if (n == 0 || 2 * n < int(pts.size())) return false;
    *mean = sum / n;
    std::nth_element(v, v + n / 2, v + n);
    *median = v[n / 2];
    return true;
}

// The interior's side lengths: the mean of edges 0 and 2, and of edges 1 and 3.
void side_pairs(const Quad &q, double *a, double *b)
{
    *a = (norm(q[1] - q[0]) + norm(q[3] - q[2])) / 2;
    *b = (norm(q[2] - q[1]) + norm(q[0] - q[3])) / 2;
}

double clamp01(double v)
{
    return std::min(1.0, std::max(0.0, v));
}

// The median of n values, the lower middle of an even count (n <= 4: sorted
// by insertion in place).
double lower_median(double v[], int n)
{
    for (int u = 1; u < n; u++)
        for (int k = u; k > 0 && v[k] < v[k - 1]; k--) std::swap(v[k], v[k - 1]);
    return v[(n - 1) / 2];
}

// The unit normal of side i (from q[i] to q[i + 1]) pointing out of the
// quadrilateral, whose doubled signed area is area2 (its winding).
cv::Point2d outward_normal(const Quad &q, int i, double area2)
{
    const cv::Point2d e = q[(i + 1) % 4] - q[i];
    return unit(area2 > 0 ? cv::Point2d(e.y, -e.x) : cv::Point2d(-e.y, e.x));
}

// Side i's profile across it, from t0 to t1 (working pixels along its outward
// normal, 0 at the side, negative inside) in half-pixel steps, averaged along
// the side's middle 70% a working pixel apart, or at 24 places spread evenly
// along a longer side (a nearer bin, its border seen in more contrast: on the
// tuning sets 24 places decide as every pixel did, in less time): into
// profile[] (at most 512 points; the count in *n). False when fewer than half
// of the places along the side have the whole profile in the image.
bool side_profile(const cv::Mat &grey, const Quad &q, int i, double area2, double t0, double t1,
                  double profile[512], int *n)
{
    cv::Point2d e = q[(i + 1) % 4] - q[i];
    const cv::Point2d normal = outward_normal(q, i, area2);
    const int along = std::max(4, std::min(24, int(norm(e) * 0.7)));
    const int nt = std::min(512, int((t1 - t0) / 0.5) + 1);
    int used = 0;
    std::fill(profile, profile + nt, 0.0);
    for (int k = 0; k < along; k++) {
        cv::Point2d o = q[i] + e * (0.15 + 0.7 * (k + 0.5) / along);
        cv::Point2d a = o + normal * t0, b = o + normal * t1;
        if (std::min(a.x, b.x) < 0 || std::min(a.y, b.y) < 0 || std::max(a.x, b.x) > grey.cols - 2 ||
            std::max(a.y, b.y) > grey.rows - 2)
            continue;
        for (int j = 0; j < nt; j++) {
            const cv::Point2d pt = o + normal * (t0 + 0.5 * j);
            profile[j] += bilinear<uint8_t, double>(grey, pt.x, pt.y);
        }
        used++;
    }
    if (used * 2 < along) return false;
    for (int j = 0; j < nt; j++) profile[j] /= used;
    *n = nt;
    return true;
}

// A side's blurred edge, read on its profile (from t0 outwards in half-pixel
// steps): the interior's level (the profile's mean up to 1.5 bands inside the
// side), the floor's (its median from 3 bands out: a grout line or a shadow
// beyond is not the floor) and their middle. False when the profile reaches
// neither.
struct EdgeLevels {
    double inside, floor, middle;
};

bool edge_levels(const double *profile, int n, double t0, double band, EdgeLevels *out)
{
    double inside = 0, floor_levels[512];
    int ni = 0, nf = 0;
    for (int j = 0; j < n; j++) {
        double t = t0 + 0.5 * j;
        if (t <= -1.5 * band) inside += profile[j], ni++;
        if (t >= 3 * band) floor_levels[nf++] = profile[j];
    }
    if (ni == 0 || nf == 0) return false;
    std::nth_element(floor_levels, floor_levels + nf / 2, floor_levels + nf);
    out->inside = inside / ni;
    out->floor = floor_levels[nf / 2];
    out->middle = (out->inside + out->floor) / 2;
    return true;
}

// Where the profile first rises through level (linearly between its points);
// false when it never does.
bool rising_crossing(const double *profile, int n, double t0, double level, double *t)
{
    for (int j = 0; j + 1 < n; j++)
        if (profile[j] < level && profile[j + 1] >= level) {
            *t = t0 + 0.5 * (j + (level - profile[j]) / (profile[j + 1] - profile[j]));
            return true;
        }
    return false;
}

// The mean over s (half-pixel steps, 0 < s < reach) of p(e + s) + p(e - s) -
// 2 middle: how far the profile leans outward from a point symmetry about (e,
// middle), in grey levels. False with fewer than 4 steps.
bool outward_lean(const double *profile, int n, double t0, double e, double middle, double reach, double *lean)
{
    auto at = [&](double t) {  // the profile at t, linearly between its points
        double j = std::min(double(n - 1), std::max(0.0, (t - t0) / 0.5));
        int j0 = std::min(n - 2, int(j));
        return profile[j0] + (profile[j0 + 1] - profile[j0]) * (j - j0);
    };
    double sum = 0;
    int m = 0;
    for (double d = 0.5; d < reach; d += 0.5, m++) sum += at(e + d) + at(e - d) - 2 * middle;
    if (m < 4) return false;
    *lean = sum / m;
    return true;
}

// [14], 3: the border's light under a wide blur. A borderless patch's edge,
// blurred by any symmetric spread (a Gaussian, the forward scatter's box, a
// defocus disc, a straight motion blur), is point-symmetric about its half
// level: at s outside the crossing it stands as far above the middle level as
// it stands below it at s inside. A white band beside the edge adds its light
// outside only, however far the blur spreads it. So each side's profile (on
// the grey before normalisation: CLAHE's mapping is not symmetric) gives
//   mean over s of (p(e + s) + p(e - s) - 2 M) / (F - D),
// D the interior's level, F the floor's beyond 3 bands, M halfway, e where the
// profile crosses M, s up to symmetry_reach bands (no further than the profile
// reaches inside; session 12: one band, where the band's light lies thickest;
// further out the tiles' shade and texture only add noise): about 0 for a
// patch, positive for a bin. The median of the sides seen (false when fewer
// than two).
bool border_symmetry(const cv::Mat &plain, const Quad &q, double band, double area2, double reach_bands,
                     double *median)
{
    double stats[4], profile[512];
    int seen = 0, n = 0;
    const double t0 = -2 * band, t1 = 6 * band;
    for (int i = 0; i < 4; i++) {
        if (!side_profile(plain, q, i, area2, t0, t1, profile, &n)) continue;
        EdgeLevels e;
        double crossing, lean;
        if (!edge_levels(profile, n, t0, band, &e) || e.floor - e.inside < 5) continue;  // no edge to mirror
        if (!rising_crossing(profile, n, t0, e.middle, &crossing)) continue;
        const double reach = std::min(reach_bands * band, crossing - t0);
        if (!outward_lean(profile, n, t0, crossing, e.middle, reach, &lean)) continue;
        stats[seen++] = lean / (e.floor - e.inside);
    }
    if (seen < 2) return false;
    *median = lower_median(stats, seen);
    return true;
}

// [14], 5: the band's light in colour (session 14). Under a blur many bands
// wide a bin's profile in any one channel is a borderless patch's, a little
// larger: the band's light, spread, is what a slightly larger dark patch would
// leave ("Against a borderless twin", docs/vision.md). Across the channels it
// is not. Each channel's outward lean (the symmetry's sum above) as a share
// of that channel's edge contrast is, for a patch, the same in every channel
// (only the crossing's error, common to all, leans it), and for a bin, that
// plus the band's excess over the floor against the floor's over the
// interior, (W - t_c) / (t_c - d) in reflectances: the water's cast and the
// camera's gain scale numerator and denominator alike and drop out. Pool
// tiles (white, pale blue, cyan, grey, blue) reflect red least against a
// white band, so a bin leans out further in red than in blue; a patch does
// not. The crossing is the three channels' mean's; the interior must be dark
// in every channel (each channel's contrast at least 4 levels and a fifth of
// the largest), or it is no black interior (a dark blue tile among pale ones
// is dark in red and green only). The median over the sides seen of the red
// share less the blue share; false when fewer than two sides show.
bool border_colour_excess(const cv::Mat planes[3], const Quad &q, double band, double area2, double reach_bands,
                          double *median)
{
    double stats[4];
    int seen = 0;
    const double t0 = -2 * band, t1 = 6 * band;
    for (int i = 0; i < 4; i++) {
        double profile[3][512], mean[512];
        int n = 0;
        bool in_view = true;
        for (int c = 0; c < 3 && in_view; c++) in_view = side_profile(planes[c], q, i, area2, t0, t1, profile[c], &n);
        if (!in_view) continue;
        for (int j = 0; j < n; j++) mean[j] = (profile[0][j] + profile[1][j] + profile[2][j]) / 3;
        EdgeLevels e;
        double crossing;
        if (!edge_levels(mean, n, t0, band, &e) || e.floor - e.inside < 5) continue;
        if (!rising_crossing(mean, n, t0, e.middle, &crossing)) continue;
        const double reach = std::min(reach_bands * band, crossing - t0);
        double lean[3], contrast[3];
        bool ok = true;
        for (int c = 0; c < 3 && ok; c++) {
            EdgeLevels ec;
            ok = edge_levels(profile[c], n, t0, band, &ec) &&
                 outward_lean(profile[c], n, t0, crossing, ec.middle, reach, &lean[c]);
            contrast[c] = ok ? ec.floor - ec.inside : 0;
        }
        if (!ok) continue;
        const double least = std::min({contrast[0], contrast[1], contrast[2]});
        const double most = std::max({contrast[0], contrast[1], contrast[2]});
        if (least < 4 || least < 0.2 * most) return false;  // not dark in every channel
        stats[seen++] = lean[2] / contrast[2] - lean[0] / contrast[0];  // red less blue (planes: B, G, R)
    }
    if (seen < 2) return false;
    *median = lower_median(stats, seen);
    return true;
}

}  // namespace

cv::Mat work_image(const cv::Mat &image, double scale)
{
    // Kept between frames (per thread): a new 640x480 buffer a frame costs
    // the kernel's fresh pages each time, more than the conversion itself.
    static thread_local cv::Mat grey, small;
    cv::Mat out;
    if (image.channels() == 3) {
        cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
        out = grey;
    } else if (image.channels() == 4) {
        cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
        out = grey;
    } else {
        out = image;
    }
    if (out.depth() != CV_8U) {
        out.convertTo(grey, CV_8U);
        out = grey;
    }
    if (scale > 0 && std::fabs(scale - 1.0) > 1e-9) {
        cv::Size size(std::max(1, int(std::lround(out.cols * scale))),
                      std::max(1, int(std::lround(out.rows * scale))));
        cv::resize(out, small, size, 0, 0, cv::INTER_AREA);
        return small;
    }
    return out;
}

double veil_share(const cv::Mat &grey)
{
    static thread_local cv::Mat hist;
    const int channel = 0, bins = 256;
    const float range[] = {0, 256};
    const float *ranges[] = {range};
    cv::calcHist(&grey, 1, &channel, cv::Mat(), hist, 1, &bins, ranges);
    const double n = double(grey.total());
    double seen = 0;
    int darkest = -1;
    for (int v = 0; v < bins; v++) {
        seen += double(hist.at<float>(v));
        if (darkest < 0 && seen >= 0.005 * n) darkest = v;
        if (seen >= 0.5 * n) return v > 0 ? double(darkest) / v : 1.0;
    }
    return 1.0;
}

bool quad_angles(const Quad &q, double angles[4])
{
    double sign = 0;
    for (int i = 0; i < 4; i++) {
        cv::Point2d prev = q[(i + 3) % 4] - q[i], next = q[(i + 1) % 4] - q[i];
        double cross = (q[i] - q[(i + 3) % 4]).cross(q[(i + 1) % 4] - q[i]);
        if (sign == 0) sign = cross;
        if (cross * sign <= 0) return false;
        double c = prev.dot(next) / (norm(prev) * norm(next));
        angles[i] = std::acos(std::max(-1.0, std::min(1.0, c))) * 180.0 / M_PI;
    }
    return true;
}

namespace {

// The mean depth of dark dips along a line parallel to side i, t working
// pixels outside it (its middle 70%, a working pixel apart): each sample's
// shortfall below the median of the 7 around it. A grout line across the line
// is a dip a few pixels wide; a slow light gradient or a caustic is none.
// Negative when the line leaves the image.
double dips_along(const cv::Mat &grey, const Quad &q, int i, double area2, double t)
{
    const cv::Point2d e = q[(i + 1) % 4] - q[i];
    const cv::Point2d normal = outward_normal(q, i, area2);
    const int n = std::min(512, std::max(8, int(norm(e) * 0.7)));
    double v[512];
    for (int k = 0; k < n; k++) {
        const cv::Point2d pt = q[i] + e * (0.15 + 0.7 * (k + 0.5) / n) + normal * t;
        if (pt.x < 0 || pt.y < 0 || pt.x >= grey.cols - 1 || pt.y >= grey.rows - 1) return -1;
        v[k] = bilinear<uint8_t, double>(grey, pt.x, pt.y);
    }
    double sum = 0;
    int m = 0;
    for (int k = 3; k + 3 < n; k++, m++) {
        double around[7];
        std::copy(v + k - 3, v + k + 4, around);
        std::nth_element(around, around + 3, around + 7);
        sum += std::max(0.0, around[3] - v[k]);
    }
    return m ? sum / m : -1;
}

// [14], 4: grout through the band. A bin's white band is one piece, with no
// grout in it; beside a borderless patch the floor's grout lines run up to
// its edge. Along each side, the dips in the band (lines at 0.35 and 0.65 of
// its width) against those on the floor beyond (1.5, 2 and 2.5 bands out):
// true when, over the sides whose floor shows grout (dips of min_floor_grout
// levels and more; two sides at least), the band's dips are in the median more
// than max_band_grout times the floor's. Where haze or blur took the grout
// away, no side shows it and nothing is decided.
bool grout_through_band(const cv::Mat &grey, const Quad &q, double band, double area2, const auv_bin_params &p)
{
    double ratios[4];
    int seen = 0;
    for (int i = 0; i < 4; i++) {
        // The floor first: where it shows no grout (haze, blur) the band is not read.
        const double out[3] = {dips_along(grey, q, i, area2, 1.5 * band), dips_along(grey, q, i, area2, 2 * band),
                               dips_along(grey, q, i, area2, 2.5 * band)};
        if (std::min({out[0], out[1], out[2]}) < 0) continue;
        const double floor = (out[0] + out[1] + out[2]) / 3;
        if (floor < p.min_floor_grout) continue;
        const double in[2] = {dips_along(grey, q, i, area2, 0.35 * band), dips_along(grey, q, i, area2, 0.65 * band)};
        if (std::min(in[0], in[1]) < 0) continue;
        ratios[seen++] = (in[0] + in[1]) / 2 / floor;
    }
    return seen >= 2 && lower_median(ratios, seen) > p.max_band_grout;
}

}  // namespace

void ColourPlanes::reset(const cv::Mat &image, cv::Size size, double sigma)
{
    image_ = &image;
    size_ = size;
    sigma_ = sigma;
    ready_ = false;
}

const cv::Mat *ColourPlanes::planes()
{
    if (!has_colour()) return nullptr;
    if (!ready_) {
        const cv::Mat *bgr = image_;
        if (image_->channels() == 4) {
            cv::cvtColor(*image_, bgr_, cv::COLOR_BGRA2BGR);
            bgr = &bgr_;
        }
        // As work_image makes the grey: INTER_AREA to the working size, then
        // the plain grey's smoothing (half_level).
        cv::resize(*bgr, small_, size_, 0, 0, cv::INTER_AREA);
        if (sigma_ > 0) cv::GaussianBlur(small_, small_, cv::Size(0, 0), sigma_);
        cv::split(small_, planes_);
        ready_ = true;
    }
    return planes_;
}

double bin_model_score(const cv::Mat &grey, const cv::Mat *plain, ColourPlanes *colour, const Quad &q,
                       const auv_bin_params &p, double geometry_score, double veil, double need_colour,
                       BorderShown *shown)
{
    if (shown) *shown = BorderShown::STEP;
    double angles[4];
    if (!quad_angles(q, angles)) return 0;
    double worst = 0;
    for (double a : angles) {
        if (a < p.min_angle_deg || a > p.max_angle_deg) return 0;
        worst = std::max(worst, std::fabs(a - 90.0));
    }
    double a, b;
    side_pairs(q, &a, &b);
    double lng = std::max(a, b), shrt = std::min(a, b);
    if (shrt < 2) return 0;
    double aspect = lng / shrt;
    if (aspect < p.min_aspect || aspect > p.max_aspect) return 0;

    // Interior: a grid over the quadrilateral's middle.
    std::vector<cv::Point2d> inside;
    for (int i = 1; i <= 5; i++)
        for (int j = 1; j <= 5; j++) {
            double s = 0.1 + 0.8 * i / 6.0, t = 0.1 + 0.8 * j / 6.0;
            inside.push_back((1 - s) * (1 - t) * q[0] + s * (1 - t) * q[1] + s * t * q[2] +
                             (1 - s) * t * q[3]);
        }
    // The white band's width in pixels, from the interior's short side.
    double inner_width = p.bin_width - 2 * p.bin_border;
    double band = shrt * p.bin_border / inner_width;
    double out = std::max(1.0, band / 2);
    double area2 = 0;
    for (int i = 0; i < 4; i++) area2 += q[i].cross(q[(i + 1) % 4]);
    // The border halfway across the white band outside each side, and the floor
    // beyond it, half a band further out.
    std::vector<cv::Point2d> border, beyond;
    for (int i = 0; i < 4; i++) {
        cv::Point2d e = q[(i + 1) % 4] - q[i];
        const cv::Point2d n = outward_normal(q, i, area2);
        for (int k = 1; k <= 6; k++) {
            border.push_back(q[i] + e * (k / 7.0) + n * out);
            beyond.push_back(q[i] + e * (k / 7.0) + n * (band + std::max(1.5, band / 2)));
        }
    }
    // [14] The band's colour excess (border_colour_excess), read at most once
    // and only when asked: -inf on a grey frame or when it does not show.
    double excess = 0;
    bool excess_read = false;
    auto colour_excess = [&]() {
        if (!excess_read) {
            excess_read = true;
            const cv::Mat *planes = colour ? colour->planes() : nullptr;
            if (!planes || !border_colour_excess(planes, q, band, area2, p.symmetry_reach, &excess))
                excess = -HUGE_VAL;
        }
        return excess;
    };
    double dark, light, floor, dark_median, light_median, floor_median;
    if (!level_at(grey, inside, &dark, &dark_median) || !level_at(grey, border, &light, &light_median))
        return 0;
    double contrast = light - dark;
    if (contrast < p.min_contrast) return 0;
    // A white border, not a dark shape on the floor: brighter than what lies
    // beyond it (medians: grout lines and caustics cross both).
    if (p.border_profiles >= 2) {
        // The border's verification on side means ([14], 2): each side's
        // profile from the interior's edge outwards, averaged along the side's
        // middle 70% (a working pixel apart), so that the sensor's and the
        // JPEG's noise average out and a border a few grey levels brighter
        // than the tiles still shows; its brightest point within 1.5 bands
        // against the median of as long a stretch of floor beyond (a median:
        // a grout line or a shadow running along the side beyond is not the
        // floor's level, and the brightest of a flat stretch is only noise
        // above it). Sides that leave the image are left out; the median step
        // of the sides seen (the lower middle of an even count) must reach
        // min_border_step, or else the border show by its symmetry
        // (border_symmetry, [14], 3). Where the brightest point lies, in bands
        // from the interior's edge, is kept for max_peak_bands.
        double steps[4], peak_at[4], profile[512];
        int seen = 0, nt = 0;
        const double reach = 1.5 * band + 1.5, start = 2 * band + 1.5, stop = start + reach;
        for (int i = 0; i < 4; i++) {
            if (!side_profile(grey, q, i, area2, 0, stop, profile, &nt)) continue;
            double peak = -1, peak_t = 0, floor_levels[512];
            int m = 0;
            for (int j = 0; j < nt; j++) {
                double t = 0.5 * j, v = profile[j];
                if (t <= reach && v > peak) {
                    peak = v;
                    peak_t = t;
                }
                if (t >= start) floor_levels[m++] = v;
            }
            if (m > 0) {
                std::nth_element(floor_levels, floor_levels + m / 2, floor_levels + m);
                peak_at[seen] = peak_t / band;
                steps[seen++] = peak - floor_levels[m / 2];
            }
        }
        if (seen >= 2 && lower_median(steps, seen) < p.min_border_step) {
            double symmetry;
            if (plain && p.min_border_symmetry > 0 &&
                border_symmetry(*plain, q, band, area2, p.symmetry_reach, &symmetry) &&
                symmetry >= p.min_border_symmetry) {
                if (shown) *shown = BorderShown::SYMMETRY;
            } else if (p.min_colour_excess > 0 && colour_excess() >= p.min_colour_excess) {
                if (shown) *shown = BorderShown::COLOUR;
            } else {
                return 0;
            }
        }
        // [14], 6: in clear water a border's light lies in its band. A white
        // band is brightest within a band of the interior's edge (blur moves
        // its peak outward only in haze); beside a borderless patch the floor
        // goes on rising past that (the edge's blurred ramp, CLAHE's halo), so
        // its "step" peaks at the window's far end. The sides' lower median.
        if (p.max_peak_bands > 0 && veil < p.haze_low && seen >= 2 && lower_median(peak_at, seen) > p.max_peak_bands)
            return 0;
    } else if (p.border_profiles > 0) {
        // The border's verification: across each side at six places, the
        // profile's brightest point within the band (wherever blur and the
        // corners' error put it) against the brightest of as long a stretch
        // of floor beyond (the same noise lifts both maxima); the median of
        // the 24 steps. A dark shape with no border steps up once and stays.
        std::vector<double> steps;
        const double reach = 1.5 * band + 1.5, start = 2 * band + 1.5, stop = start + reach;
        for (int i = 0; i < 4; i++) {
            cv::Point2d e = q[(i + 1) % 4] - q[i];
            const cv::Point2d n = outward_normal(q, i, area2);
            for (int k = 1; k <= 6; k++) {
                cv::Point2d o = q[i] + e * (k / 7.0);
                double peak = -1, floor_peak = -1;
                int m = 0;
                bool in_image = true;
                for (double t = 0; t <= stop && in_image; t += 0.5) {
                    cv::Point2d pt = o + n * t;
                    int x = int(std::lround(pt.x)), y = int(std::lround(pt.y));
                    if (x < 0 || y < 0 || x >= grey.cols || y >= grey.rows) {
                        in_image = false;
                        break;
                    }
                    double v = grey.at<uint8_t>(y, x);
                    if (t <= reach) peak = std::max(peak, v);
                    if (t >= start) {
                        floor_peak = std::max(floor_peak, v);
                        m++;
                    }
                }
                if (in_image && m > 0) steps.push_back(peak - floor_peak);
            }
        }
        if (steps.size() >= 12) {
            std::nth_element(steps.begin(), steps.begin() + long(steps.size() / 2), steps.end());
            if (steps[steps.size() / 2] < p.min_border_step) return 0;
        }
    } else if (level_at(grey, beyond, &floor, &floor_median) && light_median - floor_median < p.min_border_step) {
        return 0;
    }

    // Asked last, of the few candidates every other check passed.
    if (p.max_band_grout > 0 && grout_through_band(grey, q, band, area2, p)) return 0;
    if (need_colour > 0 && colour_excess() < need_colour) return 0;

    double expected = (p.bin_length - 2 * p.bin_border) / inner_width;
    double tol = std::max(p.max_angle_deg - 90, 90 - p.min_angle_deg);
    double s_angle = 1 - 0.5 * clamp01(worst / tol);
    double s_aspect =
        1 - 0.5 * clamp01(std::fabs(std::log(aspect / expected)) /
                          std::log(std::max(p.max_aspect / expected, expected / p.min_aspect)));
    double s_contrast = 0.5 + 0.5 * clamp01((contrast - p.min_contrast) / (3 * p.min_contrast));
    return clamp01(geometry_score) * s_angle * s_aspect * s_contrast;
}

auv_bin bin_from_interior(const Quad &q_work, double score, double scale, const auv_bin_params &p)
{
    double s = scale > 0 ? scale : 1.0;
    Quad q;
    for (int i = 0; i < 4; i++) q[i] = to_input(q_work[i], s);

    cv::Point2d c = (q[0] + q[1] + q[2] + q[3]) / 4;
    crossing(q[0], q[2], q[1], q[3], &c);
    double a, b;
    side_pairs(q, &a, &b);
    // e_long along the long sides, e_short along the others.
    cv::Point2d e02 = unit((q[1] - q[0]) + (q[2] - q[3]));
    cv::Point2d e13 = unit((q[2] - q[1]) + (q[3] - q[0]));
    bool long02 = a >= b;
    cv::Point2d e_long = long02 ? e02 : e13, e_short = long02 ? e13 : e02;
    double grow_long = p.bin_length / (p.bin_length - 2 * p.bin_border);
    double grow_short = p.bin_width / (p.bin_width - 2 * p.bin_border);

    auv_bin bin{};
    bin.center_px[0] = c.x;
    bin.center_px[1] = c.y;
    double det = e_long.cross(e_short);
    for (int i = 0; i < 4; i++) {
        // The corner's offset from the centre in the (e_long, e_short) basis, grown.
        cv::Point2d d = q[i] - c;
        double u = d.cross(e_short) / det, v = e_long.cross(d) / det;
        cv::Point2d o = c + e_long * (u * grow_long) + e_short * (v * grow_short);
        bin.corners_px[i][0] = o.x;
        bin.corners_px[i][1] = o.y;
    }
    double angle = std::atan2(e_long.y, e_long.x);
    if (angle >= M_PI / 2) angle -= M_PI;
    if (angle < -M_PI / 2) angle += M_PI;
    bin.angle = angle;
    bin.size_px[0] = std::max(a, b) * grow_long;
    bin.size_px[1] = std::min(a, b) * grow_short;
    bin.score = score;
    return bin;
}

std::vector<auv_bin> best_distinct(std::vector<auv_bin> bins)
{
    std::sort(bins.begin(), bins.end(),
              [](const auv_bin &x, const auv_bin &y) { return x.score > y.score; });
    std::vector<auv_bin> kept;
    auto inside = [](const auv_bin &outer, const auv_bin &inner) {
        std::vector<cv::Point2f> poly;
        for (const auto &c : outer.corners_px) poly.emplace_back(float(c[0]), float(c[1]));
        cv::Point2f centre(float(inner.center_px[0]), float(inner.center_px[1]));
        return cv::pointPolygonTest(poly, centre, false) >= 0;
    };
    for (const auv_bin &b : bins) {
        bool dup = false;
        for (const auv_bin &k : kept)
            if (inside(k, b) || inside(b, k)) {
                dup = true;
                break;
            }
        if (!dup) kept.push_back(b);
    }
    return kept;
}

}  // namespace vision
}  // namespace auv
