// The scene renderer: the pool floor as a texture, warped into a camera's view,
// then light and water.
#include "scene/scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include <opencv2/imgproc.hpp>

namespace auv {
namespace scene {

namespace {

const cv::Vec3d kTile(205, 200, 186);    // light tiles, BGR
const cv::Vec3d kGrout(78, 82, 76);      // dark grout
const cv::Vec3d kWhite(238, 238, 236);   // the bins' border
const cv::Vec3d kBlack(22, 22, 24);      // the bins' interior
const cv::Vec3d kWall(150, 150, 135);    // beyond the floor's edge
const double kForwardShare = 0.3;        // of the particles' attenuation, the share that
                                         // scatters light out of the beam for good (the rest
                                         // scatters it forward, blurred)
const double kForwardBlur = 0.012;       // that blur's sigma, share of the image's width
const double kAbsorb[3] = {0.6, 0.8, 1.7};  // relative loss per channel: red goes first
const double kCausticPeriod = 2.0;       // metres one caustic tile spans
const int kCausticSize = 256;
const int kNoiseSize = 1024;
const double kNoiseScale = 32.0;         // the noise tiles hold |N(0, 1)| * this
const int kShift = 4;                    // sub-texel bits for the bins' outlines

std::array<cv::Point2d, 4> rectangle(const double centre[2], double yaw, double length, double width)
{
    double c = std::cos(yaw), s = std::sin(yaw);
    const double sx[4] = {1, -1, -1, 1}, sy[4] = {1, 1, -1, -1};
    std::array<cv::Point2d, 4> out;
    for (int i = 0; i < 4; i++) {
        double x = sx[i] * length / 2, y = sy[i] * width / 2;
        out[size_t(i)] = {centre[0] + c * x - s * y, centre[1] + s * x + c * y};
    }
    return out;
}

// A tileable network of bright lines: the zero crossings of a sum of waves over
// a warped domain, every frequency a whole number of periods across the tile.
cv::Mat caustic_tile()
{
    cv::Mat m(kCausticSize, kCausticSize, CV_8U);
    for (int j = 0; j < kCausticSize; j++) {
        uint8_t *row = m.ptr<uint8_t>(j);
        for (int i = 0; i < kCausticSize; i++) {
            double x = 2 * M_PI * i / kCausticSize, y = 2 * M_PI * j / kCausticSize;
            double wx = x + 0.8 * std::sin(2 * y + 1.3) + 0.5 * std::sin(3 * x + y + 0.4);
            double wy = y + 0.8 * std::sin(2 * x + 2.1) + 0.5 * std::sin(x + 3 * y + 2.7);
            double c = std::sin(3 * wx + wy) + std::sin(-wx + 3 * wy + 1.0) +
                       std::sin(2 * wx - 2 * wy + 2.0);
            row[i] = cv::saturate_cast<uint8_t>(255.0 * std::exp(-(c * c) / 0.12));
        }
    }
    return m;
}

// Texture coordinates (i, j) of a plane grid with spacing step and origin (ox,
// oy) on the floor, to the camera's pixels.
cv::Matx33d floor_homography(const cv::Matx33d &K, const cv::Matx33d &R, const double C[3],
                             double floor_z, double ox, double oy, double step)
{
    cv::Matx33d A(step, 0, ox - C[0], 0, step, oy - C[1], 0, 0, floor_z - C[2]);
    return K * R.t() * A;
}

struct PaletteEntry {
    Palette palette;
    const char *name;
    cv::Vec3d colour;  // BGR; MIXED draws each tile from the others
};
const PaletteEntry kPalettes[] = {
    {Palette::WHITE, "white", {205, 200, 186}},
    {Palette::PALE_BLUE, "pale_blue", {214, 196, 168}},
    {Palette::CYAN, "cyan", {200, 186, 112}},
    {Palette::GREY, "grey", {168, 168, 162}},
    {Palette::MIXED, "mixed", {205, 200, 186}},
};

// A straight motion blur's kernel: a line of the given length through the centre.
cv::Mat motion_kernel(double length, double angle)
{
    int n = std::max(3, int(std::ceil(length)) | 1);
    cv::Mat k = cv::Mat::zeros(n, n, CV_32F);
    double c = (n - 1) / 2.0, dx = std::cos(angle) * length / 2, dy = std::sin(angle) * length / 2;
    cv::line(k, cv::Point(int(std::lround((c - dx) * 16)), int(std::lround((c - dy) * 16))),
             cv::Point(int(std::lround((c + dx) * 16)), int(std::lround((c + dy) * 16))), cv::Scalar(1.0),
             1, cv::LINE_AA, 4);
    double sum = cv::sum(k)[0];
    if (sum <= 0) return cv::Mat();
    return k / sum;
}

}  // namespace

bool palette_from_name(const char *name, Palette *out)
{
    for (const PaletteEntry &e : kPalettes)
        if (name && std::string(name) == e.name) {
            *out = e.palette;
            return true;
        }
    return false;
}

const char *palette_name(Palette p)
{
    for (const PaletteEntry &e : kPalettes)
        if (e.palette == p) return e.name;
    return "white";
}

Renderer::Renderer(const auv_pool &pool, double resolution, uint32_t seed,
                   const std::vector<Mark> &marks, Palette palette)
    : x0_(pool.min_corner[0]), y0_(pool.min_corner[1]), resolution_(resolution),
      floor_z_(-pool.depth)
{
    if (!(resolution > 0) || !(pool.size[0] > 0) || !(pool.size[1] > 0))
        throw std::invalid_argument("scene: the pool has no area or the resolution is not positive");
    double texels = (pool.size[0] / resolution) * (pool.size[1] / resolution);
    if (texels > 64e6) throw std::invalid_argument("scene: floor texture over 64 Mtexels");
    const int W = int(std::ceil(pool.size[0] / resolution));
    const int H = int(std::ceil(pool.size[1] / resolution));
    texture_.create(H, W, CV_8UC3);

    cv::RNG rng(seed);
    const double tile = pool.tile_size > 0 ? pool.tile_size : pool.size[0] + pool.size[1];
    const int nx = int(std::ceil(pool.size[0] / tile)), ny = int(std::ceil(pool.size[1] / tile));
    auto texel = [&](double metres) { return int(std::lround(metres / resolution)); };
    for (int ty = 0; ty < ny; ty++)
        for (int tx = 0; tx < nx; tx++) {
            double shade = 1.0 + 0.05 * (2 * rng.uniform(0.0, 1.0) - 1);
            cv::Vec3d colour = kTile;
            for (const PaletteEntry &e : kPalettes)
                if (e.palette == palette) colour = e.colour;
            if (palette == Palette::MIXED) colour = kPalettes[rng.uniform(0, 4)].colour;
            cv::Rect r(cv::Point(texel(tx * tile), texel(ty * tile)),
                       cv::Point(texel((tx + 1) * tile), texel((ty + 1) * tile)));
            texture_(r & cv::Rect(0, 0, W, H)).setTo(cv::Scalar(colour * shade));
        }
    if (pool.grout_width > 0 && pool.tile_size > 0) {
        int g = std::max(1, texel(pool.grout_width));
        for (int tx = 0; tx <= nx; tx++) {
            cv::Rect r(texel(tx * tile) - g / 2, 0, g, H);
            texture_(r & cv::Rect(0, 0, W, H)).setTo(cv::Scalar(kGrout));
        }
        for (int ty = 0; ty <= ny; ty++) {
            cv::Rect r(0, texel(ty * tile) - g / 2, W, g);
            texture_(r & cv::Rect(0, 0, W, H)).setTo(cv::Scalar(kGrout));
        }
    }
    auto draw = [&](const double centre[2], double yaw, double length, double width,
                    const cv::Scalar &colour) {
        if (length <= 0 || width <= 0) return;
        cv::Point pts[4];
        auto corners = rectangle(centre, yaw, length, width);
        for (int i = 0; i < 4; i++) {
            double u = (corners[size_t(i)].x - x0_) / resolution - 0.5;
            double v = (corners[size_t(i)].y - y0_) / resolution - 0.5;
            pts[i] = cv::Point(int(std::lround(u * (1 << kShift))), int(std::lround(v * (1 << kShift))));
        }
        cv::fillConvexPoly(texture_, pts, 4, colour, cv::LINE_AA, kShift);
    };
    for (const Mark &m : marks) draw(m.center, m.yaw, m.length, m.width, m.colour);
    for (size_t k = 0; k < pool.n_bins && k < AUV_POOL_MAX_BINS; k++) {
        const auv_pool_bin &b = pool.bins[k];
        draw(b.center, b.yaw, b.length, b.width, cv::Scalar(kWhite));
        draw(b.center, b.yaw, b.length - 2 * b.border, b.width - 2 * b.border, cv::Scalar(kBlack));
    }

    // The caustic tile repeated over the floor and one period around it, so
    // that warping it needs no wrapping (OpenCV's slow path).
    cv::Mat pattern = caustic_tile();
    int reps_x = int(std::ceil(pool.size[0] / kCausticPeriod)) + 3;
    int reps_y = int(std::ceil(pool.size[1] / kCausticPeriod)) + 3;
    cv::repeat(pattern, reps_y, reps_x, caustic_);
    // Noise as its positive and negative parts, 8-bit each, so that adding it
    // is two saturating 8-bit passes.
    cv::Mat n(kNoiseSize, kNoiseSize, CV_16SC3);
    rng.fill(n, cv::RNG::NORMAL, 0.0, kNoiseScale);
    n.convertTo(noise_up_, CV_8U);
    cv::Mat neg = -n;
    neg.convertTo(noise_down_, CV_8U);
}

cv::Mat Renderer::render(const auv_camera &cam, const double pos[3], double heading,
                         const Look &look) const
{
    // Everything but the sensor noise at look.scale of the camera's size, then
    // spread to it.
    const cv::Size full(cam.width, cam.height);
    const double scale = look.scale > 0 && look.scale < 1 ? look.scale : 1.0;
    const int w = std::max(2, int(std::lround(full.width * scale)));
    const int h = std::max(2, int(std::lround(full.height * scale)));
    const cv::Size size(w, h);
    const cv::Matx33d K = vision::camera_matrix(cam, w, h);
    double Rv[9], C[3];
    auv_camera_pose(&cam, pos, heading, Rv, C);
    const cv::Matx33d R(Rv);
    // Working images kept from frame to frame (no page faults on every frame).
    static thread_local cv::Mat floor, gain, haze, light, water, a, b, spread, boost, fgain, forward;

    cv::Matx33d H = floor_homography(K, R, C, floor_z_, x0_ + 0.5 * resolution_,
                                     y0_ + 0.5 * resolution_, resolution_);
    cv::warpPerspective(texture_, floor, cv::Mat(H), size, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                        cv::Scalar(kWall));

    // Light and water on a coarse grid (they vary slowly), then spread over the
    // image: gain (x128) multiplies the floor, haze adds the water's own colour.
    const int gw = std::max(2, w / 8), gh = std::max(2, h / 8);
    const bool turbid = look.turbidity > 0;
    gain.create(gh, gw, CV_8UC3);
    haze.create(gh, gw, CV_8UC3);
    if (turbid) fgain.create(gh, gw, CV_8UC3);
    const cv::Matx33d ray_from_pixel = R * K.inv();
    const double ca = std::cos(look.light_angle), sa = std::sin(look.light_angle);
    const double half_diag2 = (w * w + h * h) / 4.0;
    for (int gy = 0; gy < gh; gy++)
        for (int gx = 0; gx < gw; gx++) {
            double u = (gx + 0.5) * w / gw - 0.5, v = (gy + 0.5) * h / gh - 0.5;
            double du = u - (w - 1) / 2.0, dv = v - (h - 1) / 2.0;
            double lit = look.exposure * (1 + look.light_gradient * (du * ca + dv * sa) / w) *
                         (1 - look.vignette * (du * du + dv * dv) / half_diag2);
            if (look.shadow > 0 && look.shadow_radius > 0) {
                double sx = u / w - look.shadow_x, sy = (v - look.shadow_y * w) / w;
                lit *= 1 - look.shadow * std::exp(-(sx * sx + sy * sy) /
                                                  (look.shadow_radius * look.shadow_radius));
            }
            cv::Vec3d d = ray_from_pixel * cv::Vec3d(u, v, 1);
            double range = d[2] < -1e-9 ? (floor_z_ - C[2]) / d[2] * cv::norm(d) : HUGE_VAL;
            cv::Vec3b &g = gain.at<cv::Vec3b>(gy, gx), &z = haze.at<cv::Vec3b>(gy, gx);
            for (int k = 0; k < 3; k++) {
                double clear = look.visibility > 0 ? std::exp(-range * kAbsorb[k] / look.visibility)
                                                   : (range < HUGE_VAL ? 1.0 : 0.0);
                // The particles: direct light lost as exp(-c r); of it, all but
                // kForwardShare arrives again, scattered forward.
                double direct = clear * (turbid ? std::exp(-range * look.turbidity) : 1.0);
                g[k] = cv::saturate_cast<uint8_t>(128.0 * std::max(0.0, lit) * direct);
                z[k] = cv::saturate_cast<uint8_t>(look.water_colour[k] * (1 - direct) *
                                                  std::max(0.0, look.exposure));
                if (turbid) {
                    double fwd = clear * std::exp(-range * look.turbidity * kForwardShare) - direct;
                    fgain.at<cv::Vec3b>(gy, gx)[k] =
                        cv::saturate_cast<uint8_t>(128.0 * std::max(0.0, lit) * std::max(0.0, fwd));
                }
            }
        }
    cv::resize(gain, light, size, 0, 0, cv::INTER_LINEAR);
    cv::resize(haze, water, size, 0, 0, cv::INTER_LINEAR);
    if (turbid) cv::resize(fgain, forward, size, 0, 0, cv::INTER_LINEAR);

    // Caustics: two layers of the line network drifting apart, multiplied, at
    // half resolution (their lines are soft), as a gain of 1 to 1 + 3 caustics.
    if (look.caustics > 0) {
        const cv::Size half((w + 1) / 2, (h + 1) / 2);
        const cv::Matx33d Kh = vision::camera_matrix(cam, half.width, half.height);
        const double step = kCausticPeriod / kCausticSize;
        auto layer = [&](cv::Mat &dst, double zoom, double dx, double dy) {
            double period = kCausticPeriod * zoom;
            double ox = x0_ - period + std::fmod(std::fmod(dx, period) + period, period);
            double oy = y0_ - period + std::fmod(std::fmod(dy, period) + period, period);
            cv::warpPerspective(caustic_, dst,
                                cv::Mat(floor_homography(Kh, R, C, floor_z_, ox, oy, step * zoom)),
                                half, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
        };
        layer(a, 1.0, 0.05 * look.time, 0.03 * look.time);
        layer(b, 1.37, 0.7 - 0.04 * look.time, 1.1 + 0.05 * look.time);
        cv::multiply(a, b, a, 3.0 * look.caustics * 64.0 / (255.0 * 255.0));
        cv::add(a, cv::Scalar(64), a);
        cv::resize(a, spread, size, 0, 0, cv::INTER_LINEAR);
        cv::cvtColor(spread, boost, cv::COLOR_GRAY2BGR);
        cv::multiply(light, boost, light, 1.0 / 64.0);
        if (turbid) cv::multiply(forward, boost, forward, 1.0 / 64.0);
    }

    cv::Mat out;
    cv::multiply(floor, light, out, 1.0 / 128.0);
    if (turbid) {
        cv::Mat scattered;
        cv::multiply(floor, forward, scattered, 1.0 / 128.0);
        cv::GaussianBlur(scattered, scattered, cv::Size(0, 0), kForwardBlur * w);
        cv::add(out, scattered, out);
    }
    cv::add(out, water, out);
    if (look.specks > 0) {
        // Lit particles near the lens: soft bright discs of the water's colour.
        cv::RNG rng(look.seed ^ 0x5eedu);
        for (int i = 0; i < look.specks; i++) {
            cv::Point p(int(rng.uniform(0, w) * 16), int(rng.uniform(0, h) * 16));
            double bright = rng.uniform(0.5, 1.2) * std::max(0.2, look.exposure);
            cv::Scalar c(std::min(255.0, 90 + look.water_colour[0] * bright),
                         std::min(255.0, 90 + look.water_colour[1] * bright),
                         std::min(255.0, 90 + look.water_colour[2] * bright));
            cv::circle(out, p, int(rng.uniform(0.6, 2.5) * scale * 16), c, cv::FILLED, cv::LINE_AA, 4);
        }
    }
    if (look.motion_blur > 1) {
        cv::Mat k = motion_kernel(look.motion_blur * scale, look.motion_angle);
        if (!k.empty()) cv::filter2D(out, out, -1, k);
    }
    if (look.blur > 0 && (scale == 1.0 || look.blur * scale > 0.3))
        cv::GaussianBlur(out, out, cv::Size(0, 0), look.blur * scale);
    if (size != full) cv::resize(out, out, full, 0, 0, cv::INTER_LINEAR);
    if (look.noise > 0) {
        const uint32_t s = look.seed * 2654435761u;
        const int fw = full.width, fh = full.height;
        if (fw < kNoiseSize && fh < kNoiseSize) {
            cv::Rect roi(int(s % uint32_t(kNoiseSize - fw)), int((s >> 12) % uint32_t(kNoiseSize - fh)), fw, fh);
            cv::addWeighted(out, 1.0, noise_up_(roi), look.noise / kNoiseScale, 0.0, out);
            cv::addWeighted(out, 1.0, noise_down_(roi), -look.noise / kNoiseScale, 0.0, out);
        } else {
            cv::Mat n(full, CV_16SC3);
            cv::RNG(s).fill(n, cv::RNG::NORMAL, 0.0, look.noise);
            cv::add(out, n, out, cv::noArray(), CV_8U);
        }
    }
    return out;
}

bool project_bin(const auv_camera &cam, const double pos[3], double heading, double floor_z,
                 const auv_pool_bin &bin, double corners[4][2], double centre[2])
{
    auto world = rectangle(bin.center, bin.yaw, bin.length, bin.width);
    for (int i = 0; i < 4; i++) {
        const double p[3] = {world[size_t(i)].x, world[size_t(i)].y, floor_z};
        if (!auv_camera_project(&cam, cam.width, cam.height, pos, heading, p, corners[i])) return false;
    }
    const double c[3] = {bin.center[0], bin.center[1], floor_z};
    return auv_camera_project(&cam, cam.width, cam.height, pos, heading, c, centre);
}

}  // namespace scene
}  // namespace auv
