// auv-vision-gen: renders a labelled set of down-camera frames for the vision
// benchmark (bench/vision/run), deterministically from a seed.
//   auv-vision-gen --out DIR [--count N] [--seed S] [--envelope]
// Writes DIR/frame_NNNN.jpg and DIR/labels.jsonl, one line a frame:
//   {"file": "frame_0000.jpg", "altitude": A, "turbidity": C, "light": L,
//    "palette": P, "blur_px": B, "bins": [{"center_px": [x, y],
//    "corners_px": [[x, y] x4], "angle_deg": D, "full": true|false}, ...]}
// --envelope draws the operating envelope of docs/vision.md (turbid and
// coloured water, dim to bright light, every tile palette, motion blur, tilt up
// to 10 degrees, altitude 1-3.5 m, JPEG quality down to 60); without it, the
// clear-water set of the first benchmark.
// Frames also hold distractors that are not bins (lane lines, drains, dark
// patches with no border, white sheets); they are not labelled.
// "full": the whole bin is inside the frame; bins only partly inside are
// listed with false, bins out of view are left out.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "scene/scene.h"
#include "vision/vision.h"

namespace {

const char usage[] = "usage: auv-vision-gen --out DIR [--count N] [--seed S] [--envelope]\n";

struct Options {
    const char *out = nullptr;
    int count = 600;
    unsigned seed = 1;
    bool envelope = false;
};

// What a frame of the envelope is drawn with, beside the pose.
struct Conditions {
    double altitude, tilt, turbidity, light, blur_px;
    auv::scene::Palette palette;
};

enum Visible { NONE, PARTIAL, FULL };

Visible visibility(const double corners[4][2], int w, int h)
{
    std::vector<cv::Point2f> quad, frame = {{0, 0}, {float(w - 1), 0}, {float(w - 1), float(h - 1)},
                                           {0, float(h - 1)}};
    bool all = true;
    for (int i = 0; i < 4; i++) {
        quad.emplace_back(float(corners[i][0]), float(corners[i][1]));
        if (corners[i][0] < 0 || corners[i][1] < 0 || corners[i][0] > w - 1 || corners[i][1] > h - 1)
            all = false;
    }
    if (all) return FULL;
    if (cv::contourArea(quad, true) < 0) std::reverse(quad.begin(), quad.end());
    std::vector<cv::Point2f> common;
    return cv::intersectConvexConvex(quad, frame, common) > 1.0f ? PARTIAL : NONE;
}

// One frame: the scene drawn at random, rendered, labelled.
std::string frame(const Options &o, int index, const std::string &name)
{
    cv::RNG rng(uint64_t(o.seed) * 1000003u + uint64_t(index));
    auv_camera cam;
    auv_camera_default_down(&cam);
    cam.fx = cam.fy = rng.uniform(360.0, 440.0);
    const double tilt = o.envelope ? 0.175 : 0.2;  // the envelope: up to 10 degrees
    cam.pitch = M_PI / 2 + rng.uniform(-tilt, tilt);  // slight perspective
    cam.roll = o.envelope ? rng.uniform(-tilt, tilt) : rng.uniform(-0.08, 0.08);

    auv_pool pool{};
    pool.depth = 4.58;
    pool.tile_size = rng.uniform(0.2, 0.32);
    pool.grout_width = rng.uniform(0.006, 0.014);
    pool.size[0] = pool.size[1] = 12.0;
    pool.min_corner[0] = -6.0 - rng.uniform(0.0, pool.tile_size);
    pool.min_corner[1] = -6.0 - rng.uniform(0.0, pool.tile_size);

    const double altitude = o.envelope ? rng.uniform(1.0, 3.5) : rng.uniform(1.2, 4.0);
    const double pos[3] = {0, 0, -pool.depth + altitude};
    const double heading = rng.uniform(-M_PI, M_PI);

    double pick = rng.uniform(0.0, 1.0);
    int want = pick < 0.15 ? 0 : pick < 0.6 ? 1 : pick < 0.88 ? 2 : 3;
    for (int tries = 0; tries < 200 && int(pool.n_bins) < want; tries++) {
        // Most bins well inside the view, the rest anywhere around it (partly out).
        bool inside = rng.uniform(0.0, 1.0) < 0.7;
        double lo = inside ? 0.2 : -0.1, hi = inside ? 0.8 : 1.1;
        double u = rng.uniform(lo, hi) * cam.width, v = rng.uniform(lo, hi) * cam.height;
        double p[3];
        if (!auv_camera_floor_point(&cam, cam.width, cam.height, pos, heading, -pool.depth, u, v, p))
            continue;
        bool apart = true;
        for (size_t k = 0; k < pool.n_bins; k++)
            if (std::hypot(pool.bins[k].center[0] - p[0], pool.bins[k].center[1] - p[1]) < 1.2)
                apart = false;
        if (!apart) continue;
        auv_pool_bin &b = pool.bins[pool.n_bins++];
        b.center[0] = p[0];
        b.center[1] = p[1];
        b.yaw = rng.uniform(0.0, M_PI);
        b.length = 0.91;
        b.width = 0.61;
        b.border = 0.08;
    }

    // Distractors: a lane line (its end sometimes in view), a drain, a dark
    // patch the size of a bin's interior but with no border, a white sheet.
    std::vector<auv::scene::Mark> marks;
    auto somewhere = [&](double m[2]) {
        double p[3];
        double u = rng.uniform(0.1, 0.9) * cam.width, v = rng.uniform(0.1, 0.9) * cam.height;
        auv_camera_floor_point(&cam, cam.width, cam.height, pos, heading, -pool.depth, u, v, p);
        m[0] = p[0];
        m[1] = p[1];
    };
    auto mark = [&](double length, double width, cv::Scalar colour) {
        auv::scene::Mark m{};
        somewhere(m.center);
        m.yaw = rng.uniform(0.0, M_PI);
        m.length = length;
        m.width = width;
        m.colour = colour;
        marks.push_back(m);
    };
    if (rng.uniform(0.0, 1.0) < 0.3) mark(rng.uniform(1.5, 8.0), 0.25, {45, 35, 30});
    if (rng.uniform(0.0, 1.0) < 0.2) mark(0.4, 0.4, {40, 40, 40});
    if (rng.uniform(0.0, 1.0) < 0.15) mark(0.75, 0.45, {30, 30, 30});
    if (rng.uniform(0.0, 1.0) < 0.15) mark(0.8, 0.5, {235, 235, 235});
    if (o.envelope) {
        if (rng.uniform(0.0, 1.0) < 0.25) mark(1.2, 0.15, {20, 110, 230});          // a path marker
        if (rng.uniform(0.0, 1.0) < 0.2) mark(rng.uniform(3.0, 10.0), 0.04, {40, 50, 60});  // a lane rope
        if (rng.uniform(0.0, 1.0) < 0.15) mark(0.6, 0.6, {25, 25, 25});           // a dark square
    }

    auv::scene::Look look;
    look.exposure = rng.uniform(0.6, 1.2);
    look.light_gradient = rng.uniform(0.0, 0.9);
    look.light_angle = rng.uniform(0.0, 2 * M_PI);
    look.vignette = rng.uniform(0.0, 0.5);
    look.caustics = rng.uniform(0.0, 0.6);
    look.time = rng.uniform(0.0, 100.0);
    look.visibility = rng.uniform(5.0, 25.0);
    look.blur = rng.uniform(0.3, 2.5);
    look.noise = rng.uniform(1.0, 10.0);
    look.seed = uint32_t(rng.next());
    Conditions cond{altitude, tilt, 0.0, look.exposure, 2 * look.blur, auv::scene::Palette::WHITE};
    if (o.envelope) {
        // Water: clear, hazy or turbid (beam attenuation to 1/m), blue, green or neutral.
        double w = rng.uniform(0.0, 1.0);
        look.turbidity = w < 0.35 ? rng.uniform(0.0, 0.15) : w < 0.7 ? rng.uniform(0.15, 0.5)
                                                                   : rng.uniform(0.5, 1.0);
        look.visibility = rng.uniform(8.0, 25.0);
        const cv::Vec3d casts[3] = {{150, 125, 55}, {175, 135, 45}, {95, 150, 85}};
        look.water_colour = casts[rng.uniform(0, 3)] * rng.uniform(0.8, 1.1);
        look.specks = rng.uniform(0.0, 1.0) < 0.4 ? rng.uniform(5, int(20 + 80 * look.turbidity)) : 0;
        // Light: dim (half of today's) to bright sun with caustics; uneven; a shadow.
        look.exposure = rng.uniform(0.45, 1.4);
        look.caustics = rng.uniform(0.0, 0.35 + 0.5 * std::max(0.0, look.exposure - 0.8));
        if (rng.uniform(0.0, 1.0) < 0.4) {
            look.shadow = rng.uniform(0.2, 0.5);
            look.shadow_x = rng.uniform(0.2, 0.8);
            look.shadow_y = rng.uniform(0.2, 0.55);
            look.shadow_radius = rng.uniform(0.1, 0.3);
        }
        // Camera: motion blur to 8 px, defocus.
        look.motion_blur = rng.uniform(0.0, 1.0) < 0.5 ? rng.uniform(1.0, 8.0) : 0.0;
        look.motion_angle = rng.uniform(0.0, M_PI);
        look.blur = rng.uniform(0.3, 2.0);
        look.noise = rng.uniform(1.0, 8.0);
        cond.turbidity = look.turbidity;
        cond.light = look.exposure;
        cond.blur_px = std::max(look.motion_blur, 2 * look.blur);
        cond.palette = auv::scene::Palette(rng.uniform(0, 5));
    }
    auv::scene::Renderer renderer(pool, 0.004, uint32_t(rng.next()), marks, cond.palette);
    cv::Mat image = renderer.render(cam, pos, heading, look);
    int quality = o.envelope ? rng.uniform(60, 96) : rng.uniform(40, 93);
    std::string path = std::string(o.out) + "/" + name;
    if (!cv::imwrite(path, image, {cv::IMWRITE_JPEG_QUALITY, quality})) {
        fprintf(stderr, "auv-vision-gen: %s: cannot write the frame\n", path.c_str());
        exit(1);
    }

    char buf[512];
    snprintf(buf, sizeof buf,
             "{\"file\": \"%s\", \"altitude\": %.3f, \"turbidity\": %.3f, \"light\": %.3f, "
             "\"palette\": \"%s\", \"blur_px\": %.2f, \"quality\": %d, \"bins\": [",
             name.c_str(), altitude, cond.turbidity, cond.light, auv::scene::palette_name(cond.palette),
             cond.blur_px, quality);
    std::string line = buf;
    bool first = true;
    for (size_t k = 0; k < pool.n_bins; k++) {
        double c[4][2], centre[2];
        if (!auv::scene::project_bin(cam, pos, heading, -pool.depth, pool.bins[k], c, centre)) continue;
        Visible vis = visibility(c, cam.width, cam.height);
        if (vis == NONE) continue;
        double angle = std::atan2(c[0][1] - c[1][1], c[0][0] - c[1][0]) * 180 / M_PI;
        snprintf(buf, sizeof buf,
                 "%s{\"center_px\": [%.2f, %.2f], \"corners_px\": [[%.2f, %.2f], [%.2f, %.2f], "
                 "[%.2f, %.2f], [%.2f, %.2f]], \"angle_deg\": %.2f, \"full\": %s}",
                 first ? "" : ", ", centre[0], centre[1], c[0][0], c[0][1], c[1][0], c[1][1],
                 c[2][0], c[2][1], c[3][0], c[3][1], angle, vis == FULL ? "true" : "false");
        line += buf;
        first = false;
    }
    return line + "]}";
}

}  // namespace

int main(int argc, char **argv)
{
    Options o;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : nullptr;
        if (strcmp(a, "--out") == 0 && v) {
            o.out = v;
        } else if (strcmp(a, "--count") == 0 && v) {
            o.count = atoi(v);
        } else if (strcmp(a, "--envelope") == 0) {
            o.envelope = true;
            continue;
        } else if (strcmp(a, "--seed") == 0 && v) {
            o.seed = unsigned(strtoul(v, nullptr, 10));
        } else {
            fputs(usage, strcmp(a, "--help") == 0 ? stdout : stderr);
            return strcmp(a, "--help") == 0 ? 0 : 64;
        }
        i++;
    }
    if (!o.out || o.count <= 0) {
        fputs(usage, stderr);
        return 64;
    }
    cv::setNumThreads(1);
    std::string labels = std::string(o.out) + "/labels.jsonl";
    FILE *f = fopen(labels.c_str(), "w");
    if (!f) {
        perror(labels.c_str());
        return 1;
    }
    for (int i = 0; i < o.count; i++) {
        char name[32];
        snprintf(name, sizeof name, "frame_%04d.jpg", i);
        fprintf(f, "%s\n", frame(o, i, name).c_str());
    }
    if (fclose(f) != 0) {
        perror(labels.c_str());
        return 1;
    }
    return 0;
}
