// The bin detector of the original description (docs/vision.md): gradient,
// edge threshold at mean + k std, the 4-connected regions of non-edge pixels
// labelled, a rotational scan of each region's boundary from its centre of mass,
// collinear segments merged, the four longest segments' crossings as the
// candidate's corners, its angles checked.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/bin_model.h"
#include "vision/vision.h"

namespace auv {
namespace vision {

namespace {

constexpr int EDGE = -1;

struct Region {
    int label;
    int count;
    double sum_x, sum_y;
    int x0, y0, x1, y1;
};

// Gradient magnitude (float) and the edge mask: magnitude above mean + k std.
// Both Sobel derivatives (3x3) in one pass; the magnitude four pixels at a
// time (OpenCV's universal intrinsics: a scalar sqrt a pixel cost more than
// the rest of this step).
void edges(const cv::Mat &grey, double k, cv::Mat &dx, cv::Mat &dy, cv::Mat &mag, cv::Mat &edge)
{
    cv::spatialGradient(grey, dx, dy, 3);
    mag.create(grey.size(), CV_32F);
    double sum = 0, sum2 = 0;
    for (int y = 0; y < grey.rows; y++) {
        const int16_t *gx = dx.ptr<int16_t>(y), *gy = dy.ptr<int16_t>(y);
        float *m = mag.ptr<float>(y);
        int x = 0;
        cv::v_float32x4 row = cv::v_setzero_f32(), row2 = cv::v_setzero_f32();
        for (; x + 8 <= grey.cols; x += 8) {
            cv::v_int32x4 x_lo, x_hi, y_lo, y_hi;
            cv::v_expand(cv::v_load(gx + x), x_lo, x_hi);
            cv::v_expand(cv::v_load(gy + x), y_lo, y_hi);
            cv::v_float32x4 fx_lo = cv::v_cvt_f32(x_lo), fx_hi = cv::v_cvt_f32(x_hi);
            cv::v_float32x4 fy_lo = cv::v_cvt_f32(y_lo), fy_hi = cv::v_cvt_f32(y_hi);
            cv::v_float32x4 sq_lo = fx_lo * fx_lo + fy_lo * fy_lo, sq_hi = fx_hi * fx_hi + fy_hi * fy_hi;
            cv::v_float32x4 m_lo = cv::v_sqrt(sq_lo), m_hi = cv::v_sqrt(sq_hi);
            cv::v_store(m + x, m_lo);
            cv::v_store(m + x + 4, m_hi);
            row += m_lo + m_hi;
            row2 += sq_lo + sq_hi;
        }
        double row_sum = double(cv::v_reduce_sum(row)), row_sum2 = double(cv::v_reduce_sum(row2));
        for (; x < grey.cols; x++) {
            float sq = float(gx[x]) * float(gx[x]) + float(gy[x]) * float(gy[x]);
            m[x] = std::sqrt(sq);
            row_sum += double(m[x]);
            row_sum2 += double(sq);
        }
        sum += row_sum;
        sum2 += row_sum2;
    }
    double n = double(grey.total());
    double mean = sum / n;
    double sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
    cv::compare(mag, mean + k * sd, edge, cv::CMP_GT);
}

// The first x from x on where the mask's byte is not `value` (w if none);
// eight bytes at a time, the first differing byte found by its lowest set bit
// (x86 and ARM Linux are little-endian: the lowest byte comes first).
int skip_while(const uint8_t *mask, int x, int w, uint8_t value)
{
    static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "bytes in a word taken lowest first");
    const uint64_t all = value ? ~uint64_t(0) : 0;
    for (uint64_t word; x + 8 <= w; x += 8) {
        std::memcpy(&word, mask + x, 8);
        if (uint64_t differ = word ^ all) return x + (__builtin_ctzll(differ) >> 3);
    }
    while (x < w && mask[x] == value) x++;
    return x;
}

// [14] The brightest an interior may be, as a share of the image's mean:
// max_dark_ratio, rising to haze_dark_ratio as the veil share goes from
// haze_low to haze_low + 0.2 (the veil lifts a black interior towards the
// floor's level; in clear water a grey one stays out).
double dark_bound(const auv_bin_params &p, double veil)
{
    const double t = std::min(1.0, std::max(0.0, (veil - p.haze_low) / 0.2));
    return p.max_dark_ratio + (p.haze_dark_ratio - p.max_dark_ratio) * t;
}

// [14] Bright ridges as barriers between regions. A gap in an interior's ring
// of edge pixels (blur, a rope or a dark neighbour against a side) joins it to
// the white band's middle, which is not an edge, and through the band, where
// its outer edge is faint (tiles nearly as bright), to the floor: one region
// many times the interior's size, which is no candidate. Across a side the
// band is a ridge beside a dark interior. A pixel is taken out of the regions
// (added to the edge mask for the labelling) when it is brighter than any
// interior may be (min_level) and, along one direction, brighter by more than
// step than both pixels r away, one of them no brighter than min_level (the
// interior), but not so along the perpendicular direction (along the band
// its neighbours are band too): that keeps out the middles of small tiles and
// lit specks, bright every way, whose many small regions only cost time. The
// floor beside a borderless dark patch is no ridge (it rises from the patch
// and stays), so a patch that leaked stays leaked. blocked = edge | the ridges
// (in the image's margin of r: edge only); false (nothing written) when r
// rounds to 0 or the image is too small.
bool bright_ridges(const cv::Mat &grey, const cv::Mat &edge, double min_level, double r_px, double step,
                   cv::Mat &blocked)
{
    const int r = int(std::lround(r_px)), w = grey.cols, h = grey.rows;
    if (r < 1 || w <= 2 * r || h <= 2 * r) return false;
    edge.copyTo(blocked);
    // Integer thresholds with the same outcome on 8-bit levels: v > min_level
    // is v > floor(min_level), and v - m > step is v - floor(step) > m.
    const uint8_t floor_min = uint8_t(std::max(0.0, std::min(255.0, std::floor(min_level))));
    const uint8_t floor_step = uint8_t(std::max(0.0, std::min(255.0, std::floor(step))));
    // Sixteen pixels at a time (as a dozen whole-image OpenCV calls, the same
    // test cost more than the labelling).
    const cv::v_uint8x16 v_step = cv::v_setall_u8(floor_step), v_min = cv::v_setall_u8(floor_min);
    for (int y = r; y < h - r; y++) {
        const uint8_t *c = grey.ptr<uint8_t>(y), *up = grey.ptr<uint8_t>(y - r), *dn = grey.ptr<uint8_t>(y + r);
        uint8_t *out = blocked.ptr<uint8_t>(y);
        int x = r;
        for (; x + 16 <= w - r; x += 16) {
            const cv::v_uint8x16 v = cv::v_load(c + x), t = v - v_step;  // 8-bit -: saturating
            // Along one direction: brighter, less the step, than both
            // neighbours r away, one of which is dark (the interior).
            auto ridge_along = [&](const uint8_t *a, const uint8_t *b) {
                const cv::v_uint8x16 va = cv::v_load(a), vb = cv::v_load(b);
                return (t > cv::v_max(va, vb)) & (cv::v_min(va, vb) <= v_min);
            };
            const cv::v_uint8x16 across = ridge_along(c + x - r, c + x + r), down = ridge_along(up + x, dn + x);
            const cv::v_uint8x16 diag = ridge_along(up + x - r, dn + x + r), anti = ridge_along(up + x + r, dn + x - r);
            const cv::v_uint8x16 ridge = ((across ^ down) | (diag ^ anti)) & (v > v_min);
            cv::v_store(out + x, cv::v_load(out + x) | ridge);
        }
        for (; x < w - r; x++) {
            const int t = c[x] - floor_step;
            auto ridge_along = [&](uint8_t a, uint8_t b) { return t > std::max(a, b) && std::min(a, b) <= floor_min; };
            const bool across = ridge_along(c[x - r], c[x + r]), down = ridge_along(up[x], dn[x]);
            const bool diag = ridge_along(up[x - r], dn[x + r]), anti = ridge_along(up[x + r], dn[x - r]);
            if (c[x] > floor_min && ((across != down) || (diag != anti))) out[x] = 0xff;
        }
    }
    return true;
}

// Step 3's labelling: the 4-connected regions of non-edge pixels, numbered
// (1, 2, ...) in the raster order of each region's first pixel (as a flood
// fill started at each unlabelled pixel in turn would number them). Works on
// runs, a row's stretches of non-edge pixels, joined by union-find to the runs
// they touch in the row above: a frame holds a few thousand runs against
// 76800 pixels, so this takes well under half the time of flooding pixel by
// pixel (0.80 -> 0.33 ms a frame, docs/vision.md), with the same labels and
// sums. Each pixel's label (EDGE on edge pixels) is written a row at a time,
// when a row is first asked for: writing every pixel's cost more than the
// union-find, and only the rows around a few candidates are read.
class Labelling {
public:
    void label(const cv::Mat &edge);
    const std::vector<Region> &regions() const { return regions_; }
    // The label image (w x h, row-major) with rows y0..y1 (clamped to the
    // image) written; its other rows may be another frame's.
    const std::vector<int> &rows(int y0, int y1);
    // The region's mean on an 8-bit image of the same size, from its runs.
    double mean(const cv::Mat &grey, const Region &r) const;

private:
    struct Run {
        int x0, x1;  // x1 inclusive; the row is row_start_'s
        int parent;  // union-find: the run's root is its set's first run
    };
    std::vector<Run> runs_;
    std::vector<int> row_start_, label_of_, labels_;
    std::vector<uint8_t> written_;
    std::vector<Region> regions_;
    int w_ = 0, h_ = 0;
};

void Labelling::label(const cv::Mat &edge)
{
    const int w = w_ = edge.cols, h = h_ = edge.rows;
    std::vector<Run> &runs = runs_;
    std::vector<int> &row_start = row_start_;
    // As many runs and regions as a frame of this size can hold (a run and
    // an edge pixel at least each, across every row), allocated and touched
    // at the first frame: a noisier frame later in a mission then finds the
    // memory there, and the process's size does not step up with it.
    const size_t most = size_t(h) * size_t((w + 1) / 2);
    if (runs.capacity() < most) {
        runs.resize(most);
        label_of_.resize(most);
        regions_.resize(most);
    }
    runs.clear();
    row_start.assign(size_t(h) + 1, 0);
    auto root = [&](int i) {
        while (runs[size_t(i)].parent != i) {
            runs[size_t(i)].parent = runs[size_t(runs[size_t(i)].parent)].parent;  // halving
            i = runs[size_t(i)].parent;
        }
        return i;
    };
    for (int y = 0; y < h; y++) {
        const uint8_t *e = edge.ptr<uint8_t>(y);
        row_start[size_t(y)] = int(runs.size());
        for (int x = 0; x < w;) {
            x = skip_while(e, x, w, 0xff);
            if (x == w) break;
            int x0 = x;
            x = skip_while(e, x, w, 0);
            int me = int(runs.size());
            runs.push_back({x0, x - 1, me});
        }
        if (y == 0) continue;
        // Join each run to the runs of the row above that share a column.
        int a = row_start[size_t(y) - 1], a_end = row_start[size_t(y)];
        for (int i = a_end; i < int(runs.size()); i++) {
            while (a < a_end && runs[size_t(a)].x1 < runs[size_t(i)].x0) a++;
            for (int j = a; j < a_end && runs[size_t(j)].x0 <= runs[size_t(i)].x1; j++) {
                int ri = root(i), rj = root(j);
                if (ri == rj) continue;
                if (ri < rj) std::swap(ri, rj);
                runs[size_t(ri)].parent = rj;  // the earlier run stays the root
            }
        }
    }
    row_start[size_t(h)] = int(runs.size());

    regions_.clear();
    label_of_.assign(runs.size(), 0);
    for (int y = 0; y < h; y++)
        for (int i = row_start[size_t(y)]; i < row_start[size_t(y) + 1]; i++) {
            const Run &run = runs[size_t(i)];
            int r = root(i), label;
            if (r == i) {
                label = int(regions_.size()) + 1;
                regions_.push_back(Region{label, 0, 0, 0, run.x0, y, run.x1, y});
            } else {
                label = label_of_[size_t(r)];
            }
            label_of_[size_t(i)] = label;
            Region &reg = regions_[size_t(label) - 1];
            const int n = run.x1 - run.x0 + 1;
            reg.count += n;
            reg.sum_x += double(run.x0 + run.x1) * n / 2;
            reg.sum_y += double(y) * n;
            reg.x0 = std::min(reg.x0, run.x0);
            reg.x1 = std::max(reg.x1, run.x1);
            reg.y1 = y;
        }
    labels_.resize(size_t(w) * h);
    written_.assign(size_t(h), 0);
}

const std::vector<int> &Labelling::rows(int y0, int y1)
{
    for (int y = std::max(0, y0); y <= std::min(h_ - 1, y1); y++) {
        if (written_[size_t(y)]) continue;
        int *l = &labels_[size_t(y) * size_t(w_)];
        std::fill(l, l + w_, EDGE);
        for (int i = row_start_[size_t(y)]; i < row_start_[size_t(y) + 1]; i++)
            std::fill(l + runs_[size_t(i)].x0, l + runs_[size_t(i)].x1 + 1, label_of_[size_t(i)]);
        written_[size_t(y)] = 1;
    }
    return labels_;
}

double Labelling::mean(const cv::Mat &grey, const Region &r) const
{
    long sum = 0;
    for (int y = r.y0; y <= r.y1; y++) {
        const uint8_t *g = grey.ptr<uint8_t>(y);
        for (int i = row_start_[size_t(y)]; i < row_start_[size_t(y) + 1]; i++) {
            if (label_of_[size_t(i)] != r.label) continue;
            for (int x = runs_[size_t(i)].x0; x <= runs_[size_t(i)].x1; x++) sum += g[x];
        }
    }
    return double(sum) / r.count;
}

// The region's star-shaped boundary: along each of n rays from the centre of
// mass, the last pixel of the region before it leaves for good (another
// region, or max_band of edge pixels, and the region not met again within
// max_band further on), then the edge itself where the gradient
// along the ray peaks (sub-pixel). Rays that leave through the image's side
// give no point: gap_before[i] tells that rays before point i gave none.
std::vector<cv::Point2d> star_boundary(Labelling &labelling, const cv::Mat &mag, const cv::Mat &level,
                                       const Region &r, cv::Point2d c, int n, double max_band,
                                       int min_beyond, std::vector<bool> &gap_before)
{
    gap_before.clear();
    bool missed = false;
    const int w = mag.cols, h = mag.rows;
    double reach = 0;
    for (int cx : {r.x0, r.x1})
        for (int cy : {r.y0, r.y1}) reach = std::max(reach, std::hypot(cx - c.x, cy - c.y));
    reach += max_band + 2;
    // The rays read the labels no further than reach from the centre.
    const std::vector<int> &labels = labelling.rows(int(std::floor(c.y - reach)) - 1, int(std::ceil(c.y + reach)) + 1);
    const std::vector<Region> &regions = labelling.regions();
    const double inside = level.empty() ? 0 : labelling.mean(level, r);  // the interior's half-level grey
    const double step = 0.5;
    std::vector<cv::Point2d> pts;
    pts.reserve(size_t(n));
    for (int k = 0; k < n; k++) {
        double a = 2 * M_PI * k / n;
        cv::Point2d d(std::cos(a), std::sin(a));
        // stop: where the ray ends, unless the region comes back within
        // max_band further on: then what lay between was an island (a lit
        // speck's ring of edges, wider along a ray than max_band, or a speck
        // of at least min_beyond pixels), not the boundary.
        double last_in = 0, t = 0, stop = -1;
        for (t = step; t < reach; t += step) {
            int x = int(std::lround(c.x + t * d.x)), y = int(std::lround(c.y + t * d.y));
            if (x < 0 || y < 0 || x >= w || y >= h) break;
            int l = labels[size_t(y) * w + x];
            if (l == r.label) {
                last_in = t;  // inside again after an edge pixel: a hole, not the boundary
                stop = -1;
            } else if (stop >= 0) {
                if (t - stop > max_band) break;
            } else if (l != EDGE && regions[size_t(l - 1)].count >= min_beyond) {
                stop = t;  // another region beyond the edge band (not a speck between edges)
            } else if (t - last_in > max_band) {
                stop = t;  // a wide band: its first max_band still holds the edge
            }
        }
        if (stop < 0) {  // out through the image's side
            missed = true;
            continue;
        }
        t = stop;
        if (!level.empty()) {
            // The edge where the grey level crosses halfway from the interior
            // to the brightest of the band beyond (the border): a blurred step
            // keeps its half level where the step was, and the crossing
            // averages the noise the gradient's peak follows.
            double bright = -1;
            const double far = t + 2 * max_band;
            for (double s = last_in; s <= far; s += step)
                bright = std::max(bright, double(bilinear<uint8_t>(level, c.x + s * d.x, c.y + s * d.y)));
            const double half = (inside + bright) / 2;
            bool found = false;
            double prev = -1, at = 0;
            if (bright - inside > 6) {
                for (double s = std::max(0.0, last_in - max_band); s <= far; s += step) {
                    double v = double(bilinear<uint8_t>(level, c.x + s * d.x, c.y + s * d.y));
                    if (prev >= 0 && prev < half && v >= half) {
                        at = s - step + step * (half - prev) / std::max(1e-9, v - prev);
                        found = true;
                        break;
                    }
                    prev = v;
                }
            }
            if (found) {
                pts.push_back(c + d * at);
                gap_before.push_back(missed);
                missed = false;
                continue;
            }
        }
        // The edge: where the gradient magnitude peaks across the band.
        double best_t = last_in, best = -1;
        for (double s = last_in; s <= t; s += step) {
            double v = double(bilinear<float>(mag, c.x + s * d.x, c.y + s * d.y));
            if (v > best) {
                best = v;
                best_t = s;
            }
        }
        float before = bilinear<float>(mag, c.x + (best_t - step) * d.x, c.y + (best_t - step) * d.y);
        float after = bilinear<float>(mag, c.x + (best_t + step) * d.x, c.y + (best_t + step) * d.y);
        double den = double(before) - 2 * best + double(after);
        double shift = den < 0 ? 0.5 * (double(before) - double(after)) / den : 0;
        shift = std::max(-0.5, std::min(0.5, shift));
        pts.push_back(c + d * (best_t + shift * step));
        gap_before.push_back(missed);
        missed = false;
    }
    // Rays missed after the last point are a gap before the first.
    if (missed && !gap_before.empty()) gap_before[0] = true;
    return pts;
}

// Whether the bright ridges closed region r: whether, without them, r would
// have run on, through a ridge pixel next to it (not an edge pixel, yet
// labelled EDGE), into more than a tenth as many non-edge pixels again as r
// holds (a leak: enough to spoil its shape), rather than into a few (a lit
// speck's middle). A flood over the non-edge pixels outside r from each such
// pixel, stopped once that many are reached.
bool closed_by_ridges(Labelling &labelling, const cv::Mat &edge, const Region &r)
{
    const int w = edge.cols, h = edge.rows;
    static thread_local std::vector<int> seen;
    static thread_local std::vector<int> queue;
    static thread_local int stamp = 0;
    if (seen.size() != size_t(w) * h) {
        seen.assign(size_t(w) * h, 0);
        stamp = 0;
    }
    if (++stamp == 0) {  // wrapped: start the stamps again
        std::fill(seen.begin(), seen.end(), 0);
        stamp = 1;
    }
    const int budget = std::max(16, r.count / 10);
    // The flood reads no further than budget + 2 pixels from the region.
    const std::vector<int> &labels = labelling.rows(r.y0 - budget - 3, r.y1 + budget + 3);
    int reached = 0;
    auto open = [&](int x, int y) {  // a non-edge pixel outside r, not yet reached
        if (x < 0 || y < 0 || x >= w || y >= h) return false;
        size_t i = size_t(y) * w + x;
        return seen[i] != stamp && labels[i] != r.label && !edge.at<uint8_t>(y, x);
    };
    for (int y = r.y0; y <= r.y1; y++)
        for (int x = r.x0; x <= r.x1; x++) {
            if (labels[size_t(y) * w + x] != r.label) continue;
            const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
            for (int k = 0; k < 4; k++) {
                if (!open(nx[k], ny[k]) || labels[size_t(ny[k]) * w + nx[k]] != EDGE) continue;
                queue.clear();
                queue.push_back(ny[k] * w + nx[k]);
                seen[size_t(queue.back())] = stamp;
                for (size_t head = 0; head < queue.size(); head++) {
                    if (++reached > budget) return true;
                    const int qx = queue[head] % w, qy = queue[head] / w;
                    const int mx[4] = {qx - 1, qx + 1, qx, qx}, my[4] = {qy, qy, qy - 1, qy + 1};
                    for (int j = 0; j < 4; j++)
                        if (open(mx[j], my[j])) {
                            seen[size_t(my[j]) * w + mx[j]] = stamp;
                            queue.push_back(my[j] * w + mx[j]);
                        }
                }
            }
        }
    return false;
}

double turn_deg(cv::Point2d a, cv::Point2d b)
{
    double na = std::hypot(a.x, a.y), nb = std::hypot(b.x, b.y);
    if (na < 1e-9 || nb < 1e-9) return 0;
    double c = a.dot(b) / (na * nb);
    return std::acos(std::max(-1.0, std::min(1.0, c))) * 180 / M_PI;
}

struct Segment {
    int first, last;  // indices into the boundary, last may pass its end (wraps)
    double length;
    bool gap;         // the chord across rays that gave no point: not a side
};

// Merges consecutive boundary segments while they stay nearly collinear: every
// point of the merged run within tol (plus 3% of its length, so that a slightly
// rounded corner at its start does not split a long side) of the line through
// its two ends. Starts after a gap in the boundary (where the image's side cut
// the region), else at the sharpest corner, so that no side is split at the
// start; never merges across a gap.
std::vector<Segment> merge_collinear(const std::vector<cv::Point2d> &pts,
                                     const std::vector<bool> &gap_before, double tol)
{
    const int n = int(pts.size());
    auto wrap = [&](int i) { return size_t(((i % n) + n) % n); };
    auto at = [&](int i) { return pts[wrap(i)]; };
    int start = -1;
    for (int i = 0; i < n && start < 0; i++)
        if (gap_before[size_t(i)]) start = i;
    if (start < 0) {
        double sharpest = -1;
        for (int i = 0; i < n; i++) {
            double t = turn_deg(at(i) - at(i - 2), at(i + 2) - at(i));
            if (t > sharpest) {
                sharpest = t;
                start = i;
            }
        }
    }
    auto straight = [&](int s, int e) {
        cv::Point2d a = at(s), d = at(e) - a;
        double len = std::hypot(d.x, d.y);
        if (len < 1e-9) return true;
        for (int k = s + 1; k < e; k++)
            if (std::fabs(d.cross(at(k) - a)) / len > tol + 0.03 * len) return false;
        return true;
    };
    std::vector<Segment> segs;
    auto push = [&](int s, int e, bool gap) {
        segs.push_back({s, e, std::hypot(at(e).x - at(s).x, at(e).y - at(s).y), gap});
    };
    int s = start, e = start;  // the run [s, e]; empty while e == s
    for (int j = start + 1; j <= start + n; j++) {
        if (gap_before[wrap(j)]) {
            if (e > s) push(s, e, false);
            push(j - 1, j, true);
            s = e = j;
        } else if (e == s || straight(s, j)) {
            e = j;
        } else {
            push(s, e, false);
            s = e;
            e = j;
        }
    }
    if (e > s) push(s, e, false);
    return segs;
}

// The line through a segment's points (least squares), leaving out the points
// next to the corners, which the rounding of the edge pulls off the side.
cv::Vec4f fit_side(const std::vector<cv::Point2d> &pts, const Segment &seg)
{
    const int n = int(pts.size());
    std::vector<cv::Point2f> side;
    int first = seg.first, last = seg.last;
    if (last - first >= 4) {
        first++;
        last--;
    }
    for (int i = first; i <= last; i++) {
        const cv::Point2d &p = pts[size_t(i % n)];
        side.emplace_back(float(p.x), float(p.y));
    }
    cv::Vec4f line;
    cv::fitLine(side, line, cv::DIST_L2, 0, 0.01, 0.01);
    return line;
}

bool cross_lines(const cv::Vec4f &a, const cv::Vec4f &b, cv::Point2d *out)
{
    cv::Point2d da(a[0], a[1]), pa(a[2], a[3]), db(b[0], b[1]), pb(b[2], b[3]);
    double den = da.cross(db);
    if (std::fabs(den) < 1e-6) return false;
    double t = (pb - pa).cross(db) / den;
    *out = pa + da * t;
    return true;
}

// The length of the segments (of segs) that lie on quadrilateral q: the four
// sides (longest, q's lines were fitted to them) and each other segment whose
// every point is within tol of one of q's sides (as a line segment between its
// corners) or within corner_r of one of its corners.
double quad_coverage(const std::vector<cv::Point2d> &pts, const std::vector<Segment> &segs,
                     const std::vector<Segment> &sides, const Quad &q, double tol, double corner_r)
{
    const int n = int(pts.size());
    auto on_quad = [&](const cv::Point2d &p) {
        for (size_t k = 0; k < 4; k++) {
            const cv::Point2d a = q[k], b = q[(k + 1) % 4], d = b - a;
            if (std::hypot(p.x - a.x, p.y - a.y) <= corner_r) return true;
            double len2 = d.dot(d);
            if (len2 < 1e-9) continue;
            double t = (p - a).dot(d) / len2;
            if (t < 0 || t > 1) continue;
            if (std::fabs(d.cross(p - a)) / std::sqrt(len2) <= tol) return true;
        }
        return false;
    };
    double covered = 0;
    for (const Segment &g : segs) {
        const bool side = std::any_of(sides.begin(), sides.end(),
                                      [&](const Segment &k) { return k.first == g.first && k.last == g.last; });
        bool every_point = true;
        for (int i = g.first; i <= g.last && every_point && !side; i++) every_point = on_quad(pts[size_t(i % n)]);
        if (side || every_point) covered += g.length;
    }
    return covered;
}

double quad_area(const Quad &q)
{
    double a = 0;
    for (int i = 0; i < 4; i++) a += q[size_t(i)].cross(q[size_t((i + 1) % 4)]);
    return std::fabs(a) / 2;
}

// The quadrilateral's area inside the image.
double area_in_image(const Quad &q, int w, int h)
{
    std::vector<cv::Point2f> quad, frame = {{-0.5f, -0.5f},
                                           {float(w) - 0.5f, -0.5f},
                                           {float(w) - 0.5f, float(h) - 0.5f},
                                           {-0.5f, float(h) - 0.5f}},
                                  common;
    for (const cv::Point2d &v : q) quad.emplace_back(float(v.x), float(v.y));
    if (cv::contourArea(quad, true) < 0) std::reverse(quad.begin(), quad.end());
    return double(cv::intersectConvexConvex(quad, frame, common));
}

}  // namespace

const char *region_fate_name(RegionFate fate)
{
    switch (fate) {
    case RegionFate::TOO_LARGE: return "too large";
    case RegionFate::TOO_BRIGHT: return "too bright";
    case RegionFate::NOT_STAR_SHAPED: return "not star-shaped";
    case RegionFate::FEW_RAYS: return "few rays";
    case RegionFate::FEW_SIDES: return "few sides";
    case RegionFate::LOW_COVERAGE: return "coverage";
    case RegionFate::NO_CORNERS: return "no corners";
    case RegionFate::CORNERS_FAR: return "corners far";
    case RegionFate::OUT_OF_VIEW: return "out of view";
    case RegionFate::LOW_FILL: return "fill";
    case RegionFate::BIN_MODEL: return "bin model";
    case RegionFate::CLOSED_BY_RIDGES: return "closed by ridges";
    case RegionFate::FOUND: return "found";
    }
    return "?";
}

namespace {

// One scale's search: its images and their regions. The working scale's, and
// [14] in hazy frames the coarse one's, at half the working scale.
struct Pass {
    double s = 1;  // the pass's image over the input's size
    cv::Mat level8, flat, soft, dx, dy, mag, edge, model, blocked, small;
    cv::Mat level;  // the smoothed grey before normalisation (empty: half_level off)
    Labelling labelling;
    bool ridges = false;
    double image_mean = 0;
};

// Steps 0-3 on grey (the pass's scale): normalisation, gradient, edges, the
// bright ridges, the regions. pass.model is the normalised grey the regions'
// darkness and the bin model are read on.
void prepare(Pass &pass, cv::Mat grey, const auv_bin_params &p, double interior_bound)
{
    const int w = grey.cols, h = grey.rows;
    const double s = pass.s;
    // The smoothed grey before normalisation, that the boundary's half level
    // is taken on (a crossing halfway between two levels does not move under
    // haze or gain; CLAHE's mapping, changing across the image, would move it).
    pass.level = cv::Mat();
    if (p.half_level > 0) {
        cv::GaussianBlur(grey, pass.level8, cv::Size(0, 0), p.half_level * s);
        pass.level = pass.level8;
    }
    if (p.clahe_clip > 0) {
        // Contrast normalisation: haze lifts the interior and washes the border
        // out; equalising each tile's histogram (clipped) gives it its steps back.
        static thread_local cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE();
        int tx = std::max(1, int(std::lround(p.clahe_tiles)));
        int ty = std::max(1, int(std::lround(p.clahe_tiles * h / std::max(1, w))));
        clahe->setClipLimit(p.clahe_clip);
        clahe->setTilesGridSize(cv::Size(tx, ty));
        clahe->apply(grey, pass.flat);
        grey = pass.flat;
    }
    if (p.smooth > 0) {
        cv::GaussianBlur(grey, pass.soft, cv::Size(0, 0), p.smooth * s);
        edges(pass.soft, p.edge_k, pass.dx, pass.dy, pass.mag, pass.edge);
    } else {
        edges(grey, p.edge_k, pass.dx, pass.dy, pass.mag, pass.edge);
    }
    // The normalised grey smoothed by half_level once the edges are taken: the
    // regions' darkness, the image's mean and the bin model's levels are all
    // read on it.
    if (p.half_level > 0) {
        cv::GaussianBlur(grey, pass.model, cv::Size(0, 0), p.half_level * s);
    } else {
        grey.copyTo(pass.model);
    }
    pass.image_mean = cv::mean(pass.model)[0];
    pass.ridges = bright_ridges(pass.model, pass.edge, interior_bound * pass.image_mean, p.ridge_px * s,
                                p.ridge_step, pass.blocked);
    pass.labelling.label(pass.ridges ? pass.blocked : pass.edge);
}

// A candidate interior from steps 4-7: its quadrilateral (the pass's pixels),
// the share of its boundary on the four sides, whether the image's side cuts it.
struct Candidate {
    Quad q;
    double coverage;
    bool cut;
};

// Steps 4-7 on each of the pass's regions; judge(candidate, region) gives the
// fate of each that comes through (the bin model's).
template <typename Judge>
void search(Pass &pass, const auv_bin_params &p, double interior_bound, std::vector<RegionTrace> *trace,
            Judge judge)
{
    const double s = pass.s;
    const int w = pass.model.cols, h = pass.model.rows;
    Labelling &labelling = pass.labelling;
    const cv::Mat &grey = pass.model;
    const std::vector<Region> &regions = labelling.regions();
    const double min_area = std::max(16.0, p.min_area * s * s);
    const double max_area = p.max_area * w * h;
    const double max_band = std::max(2.0, p.max_band * s);
    const int min_beyond = std::max(1, int(std::lround(p.min_beyond * s * s)));
    static thread_local std::vector<bool> gaps;
    for (const Region &r : regions) {
        cv::Point2d c(r.sum_x / r.count, r.sum_y / r.count);
        auto record = [&](RegionFate fate) {
            if (!trace) return;
            const cv::Point2d at = to_input(c, s);
            trace->push_back({{at.x, at.y}, r.count / (s * s), fate});
        };
        if (r.count < min_area) continue;
        if (r.count > max_area) {
            record(RegionFate::TOO_LARGE);
            continue;
        }
        // A region cut by the image's side may still show its four sides (a
        // corner cut off); its candidate must then lie mostly in the image.
        const bool cut = r.x0 == 0 || r.y0 == 0 || r.x1 == w - 1 || r.y1 == h - 1;
        if (labelling.mean(grey, r) > interior_bound * pass.image_mean) {
            record(RegionFate::TOO_BRIGHT);
            continue;
        }
        // Star-shaped about its centre of mass, or not a bin's interior.
        const int cx = int(std::lround(c.x)), cy = int(std::lround(c.y));
        if (labelling.rows(cy, cy)[size_t(cy) * w + size_t(cx)] != r.label) {
            record(RegionFate::NOT_STAR_SHAPED);
            continue;
        }

        std::vector<cv::Point2d> pts =
            star_boundary(labelling, pass.mag, pass.level, r, c, p.rays, max_band, min_beyond, gaps);
        if (int(pts.size()) < std::max(8, cut ? p.rays / 2 : p.rays * 3 / 4)) {
            record(RegionFate::FEW_RAYS);
            continue;
        }
        std::vector<Segment> segs = merge_collinear(pts, gaps, std::max(0.5, p.merge_px * s));
        segs.erase(std::remove_if(segs.begin(), segs.end(), [](const Segment &g) { return g.gap; }),
                   segs.end());
        if (segs.size() < 4) {
            record(RegionFate::FEW_SIDES);
            continue;
        }
        double perimeter = 0;
        for (const Segment &g : segs) perimeter += g.length;
        std::vector<Segment> longest = segs;
        std::partial_sort(longest.begin(), longest.begin() + 4, longest.end(),
                          [](const Segment &a, const Segment &b) { return a.length > b.length; });
        longest.resize(4);
        double on_sides = 0;
        for (const Segment &g : longest) on_sides += g.length;
        double coverage = on_sides / perimeter;
        // With coverage_corner_px the share is read again on the quadrilateral
        // below; without it a region short of it needs no lines fitted.
        const double corner_r = p.coverage_corner_px * s;
        if (corner_r <= 0 && coverage < p.min_coverage) {
            record(RegionFate::LOW_COVERAGE);
            continue;
        }
        std::sort(longest.begin(), longest.end(),
                  [](const Segment &a, const Segment &b) { return a.first < b.first; });

        Quad q;
        bool ok = true;
        for (int i = 0; i < 4 && ok; i++)
            ok = cross_lines(fit_side(pts, longest[size_t(i)]),
                             fit_side(pts, longest[size_t((i + 1) % 4)]), &q[size_t(i)]);
        // The quadrilateral's share of the boundary: besides the four sides,
        // each other segment whose every point lies within merge_px of a side
        // (between its corners) or within corner_r of a corner (a corner
        // rounded by blur, or a side split once more).
        if (ok && corner_r > 0)
            coverage = quad_coverage(pts, segs, longest, q, std::max(0.5, p.merge_px * s), corner_r) / perimeter;
        if (coverage < p.min_coverage) {
            record(RegionFate::LOW_COVERAGE);
            continue;
        }
        if (!ok) {
            record(RegionFate::NO_CORNERS);
            continue;
        }
        // Each corner near the region: far crossings come from nearly parallel sides.
        double span = std::max(r.x1 - r.x0, r.y1 - r.y0) + 2 * max_band;
        for (const cv::Point2d &v : q)
            if (v.x < r.x0 - span / 4 || v.x > r.x1 + span / 4 || v.y < r.y0 - span / 4 ||
                v.y > r.y1 + span / 4)
                ok = false;
        if (!ok) {
            record(RegionFate::CORNERS_FAR);
            continue;
        }
        double area = quad_area(q), seen = cut ? area_in_image(q, w, h) : area;
        if (seen < 0.8 * area) {
            record(RegionFate::OUT_OF_VIEW);
            continue;
        }
        double fill = r.count / std::max(1.0, seen);
        if (fill < p.min_fill || fill > 1.1) {
            record(RegionFate::LOW_FILL);
            continue;
        }
        record(judge(Candidate{q, coverage, cut}, r));
    }
}

}  // namespace

std::vector<auv_bin> find_bins(const cv::Mat &image, const auv_bin_params &p, std::vector<RegionTrace> *trace,
                               cv::Mat *barriers)
{
    if (barriers) barriers->release();
    std::vector<auv_bin> found;
    if (image.empty()) return found;
    const double s = p.scale > 0 ? p.scale : 1.0;
    // The passes' images, kept between frames (per thread): fresh buffers a
    // frame cost the kernel's new pages, as much as some of the steps.
    static thread_local Pass fine, coarse;
    static thread_local ColourPlanes colour;
    cv::Mat grey = work_image(image, s);
    const int w = grey.cols, h = grey.rows;
    if (w < 16 || h < 16) return found;  // no bin fits
    colour.reset(image, grey.size(), p.half_level * s);
    const bool run_coarse = p.coarse_veil <= 1 && colour.has_colour() && w >= 32 && h >= 32;
    // (The veil's histogram only where the bound can rise with it, the coarse
    // search may run or the bin model asks it; 1, haze, where none does.)
    const double veil =
        p.haze_dark_ratio != p.max_dark_ratio || run_coarse || p.max_peak_bands > 0 ? veil_share(grey) : 1.0;
    const double interior_bound = p.haze_dark_ratio != p.max_dark_ratio ? dark_bound(p, veil) : p.max_dark_ratio;
    fine.s = s;
    prepare(fine, grey, p, interior_bound);
    if (barriers) (fine.ridges ? fine.blocked : fine.edge).copyTo(*barriers);

    // Step 8 and 9 for a candidate of either pass, q in the working pixels;
    // need_colour as bin_model_score's.
    auto judge = [&](Pass &own, const Candidate &c, const Region &r, const Quad &q, double need_colour) {
        BorderShown shown;
        double score = bin_model_score(fine.model, &fine.level8, &colour, q, p, c.coverage, veil, need_colour, &shown);
        if (score <= 0 || (c.cut && score < p.min_cut_score)) return RegionFate::BIN_MODEL;
        // A region the bright ridges closed has a border bright enough to
        // stand as a ridge: it must show the step. The symmetry and the colour
        // are for borders blurred into the interior's edge, which stand as no
        // ridge. (Asked only of the few that pass by those: the flood costs
        // time. On the tuning sets the colour's bins are the same either way.)
        if (shown != BorderShown::STEP && own.ridges && closed_by_ridges(own.labelling, own.edge, r))
            return RegionFate::CLOSED_BY_RIDGES;
        found.push_back(bin_from_interior(q, score, s, p));
        return RegionFate::FOUND;
    };
    search(fine, p, interior_bound, trace,
           [&](const Candidate &c, const Region &r) { return judge(fine, c, r, c.q, 0); });

    // [14] The coarse search (step 10), in hazy colour frames: steps 0-7 again
    // at half the working scale, each candidate judged by the working pass's
    // bin model and asked the border's colour as well.
    if (run_coarse && veil >= p.coarse_veil) {
        coarse.s = s / 2;
        cv::resize(grey, coarse.small, cv::Size(w / 2, h / 2), 0, 0, cv::INTER_AREA);
        prepare(coarse, coarse.small, p, interior_bound);
        search(coarse, p, interior_bound, nullptr, [&](const Candidate &c, const Region &r) {
            Quad q;  // in the working pixels, as the working pass's are in the input's
            for (size_t i = 0; i < 4; i++) q[i] = to_input(c.q[i], coarse.s / s);
            return judge(coarse, c, r, q, p.coarse_min_colour);
        });
    }
    return best_distinct(found);
}

}  // namespace vision
}  // namespace auv
