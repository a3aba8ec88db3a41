/* lib/vision on frames rendered by lib/scene with known answers: the camera
 * model, the bin detector (and its baseline), negatives that must not become
 * bins, and the C-callable image API. */
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "scene/scene.h"
#include "vision/vision.h"

// cmocka after the C++ headers: its macros (fail, ...) clash with theirs.
#include <cstdarg>
#include <cstddef>
#include <csetjmp>
#include <cstdint>
extern "C" {
#include <cmocka.h>
}

namespace {

const double kDepth = 4.58;

auv_pool pool_around(double tile = 0.3)
{
    auv_pool pool{};
    pool.min_corner[0] = pool.min_corner[1] = -6.05;
    pool.size[0] = pool.size[1] = 12;
    pool.depth = kDepth;
    pool.tile_size = tile;
    pool.grout_width = 0.01;
    return pool;
}

void add_bin(auv_pool &pool, double x, double y, double yaw)
{
    auv_pool_bin &b = pool.bins[pool.n_bins++];
    b.center[0] = x;
    b.center[1] = y;
    b.yaw = yaw;
    b.length = 0.91;
    b.width = 0.61;
    b.border = 0.08;
}

struct View {
    auv_camera cam;
    double pos[3];
    double heading;
};

View down_view(double altitude, double heading)
{
    View v;
    auv_camera_default_down(&v.cam);
    v.pos[0] = 0;
    v.pos[1] = 0;
    v.pos[2] = -kDepth + altitude;
    v.heading = heading;
    return v;
}

cv::Mat render(const auv_pool &pool, const View &v, double caustics = 0.2, double noise = 3,
               double resolution = 0.004)
{
    auv::scene::Renderer r(pool, resolution, 5);
    auv::scene::Look look;
    look.caustics = caustics;
    look.noise = noise;
    look.time = 12;
    return r.render(v.cam, v.pos, v.heading, look);
}

// A filled rectangle (anti-aliased) at centre, size, rotated deg degrees.
void fill_rect(cv::Mat &img, cv::Point2f centre, cv::Size2f size, double deg, cv::Scalar colour)
{
    cv::Point2f pts[4];
    cv::RotatedRect(centre, size, float(deg)).points(pts);
    cv::Point ip[4];
    for (int i = 0; i < 4; i++) ip[i] = cv::Point(cvRound(pts[i].x), cvRound(pts[i].y));
    cv::fillConvexPoly(img, ip, 4, colour, cv::LINE_AA);
}

auv_bin_params params()
{
    auv_bin_params p;
    auv_bin_params_default(&p);
    return p;
}

double dist(const double a[2], const double b[2])
{
    return std::hypot(a[0] - b[0], a[1] - b[1]);
}

// The detection nearest the bin's projected centre, checked against its truth.
void expect_bin(const std::vector<auv_bin> &found, const auv_pool_bin &truth, const View &v,
                double centre_tol, double corner_tol)
{
    double corners[4][2], centre[2];
    assert_true(auv::scene::project_bin(v.cam, v.pos, v.heading, -kDepth, truth, corners, centre));
    assert_false(found.empty());
    const auv_bin *best = &found[0];
    for (const auv_bin &b : found)
        if (dist(b.center_px, centre) < dist(best->center_px, centre)) best = &b;
    if (dist(best->center_px, centre) > centre_tol)
        fail_msg("bin at (%.1f, %.1f) found at (%.1f, %.1f)", centre[0], centre[1],
                 best->center_px[0], best->center_px[1]);
    // Each true corner has a detected corner near it.
    for (auto &c : corners) {
        double nearest = 1e9;
        for (auto &d : best->corners_px) nearest = std::min(nearest, dist(c, d));
        if (nearest > corner_tol) fail_msg("corner (%.1f, %.1f) off by %.1f px", c[0], c[1], nearest);
    }
    // Orientation of the long side, modulo a half turn.
    double tl = std::atan2(corners[0][1] - corners[1][1], corners[0][0] - corners[1][0]);
    double diff = std::remainder(best->angle - tl, M_PI);
    assert_true(std::fabs(diff) < 3 * M_PI / 180);
    assert_true(best->score > 0.3 && best->score <= 1.0);
}

// A test of one of the detector's rules: the frame's bin is found with the
// defaults (and checked against its truth) but not with `without` (the rule
// turned off), so the frame still needs the rule; the same scene with a
// borderless patch instead of the bin is no bin either way.
void expect_found_only_with(const cv::Mat &bin, const cv::Mat &patch, const auv_pool_bin &truth, const View &v,
                            const auv_bin_params &without, const char *rule, double centre_tol, double corner_tol)
{
    if (!auv::vision::find_bins(bin, without).empty())
        fail_msg("the bin was found without %s: the test no longer tests it", rule);
    std::vector<auv_bin> found = auv::vision::find_bins(bin, params());
    assert_int_equal(found.size(), 1);
    expect_bin(found, truth, v, centre_tol, corner_tol);
    if (!auv::vision::find_bins(patch, params()).empty()) fail_msg("a borderless patch became a bin");
    if (!auv::vision::find_bins(patch, without).empty()) fail_msg("a borderless patch became a bin without %s", rule);
}

// The camera model: the image's centre straight below, its top ahead of the
// vehicle, projection and back-projection inverse of each other.
void camera_model(void **)
{
    View v = down_view(2.0, 0.0);
    double w[3];
    assert_true(auv_camera_floor_point(&v.cam, 640, 480, v.pos, v.heading, -kDepth, 319.5, 239.5, w));
    assert_true(std::fabs(w[0]) < 1e-9 && std::fabs(w[1]) < 1e-9);
    assert_true(std::fabs(w[2] + kDepth) < 1e-9);
    // 40 pixels up the image is 40 / fx * altitude ahead (+x at heading 0).
    assert_true(auv_camera_floor_point(&v.cam, 640, 480, v.pos, 0.0, -kDepth, 319.5, 199.5, w));
    assert_true(std::fabs(w[0] - 0.2) < 1e-9 && std::fabs(w[1]) < 1e-9);
    // Right in the image is the vehicle's right (-y); at heading pi/2 ahead is +y.
    assert_true(auv_camera_floor_point(&v.cam, 640, 480, v.pos, 0.0, -kDepth, 359.5, 239.5, w));
    assert_true(std::fabs(w[1] + 0.2) < 1e-9);
    assert_true(auv_camera_floor_point(&v.cam, 640, 480, v.pos, M_PI / 2, -kDepth, 319.5, 199.5, w));
    assert_true(std::fabs(w[1] - 0.2) < 1e-9 && std::fabs(w[0]) < 1e-9);
    // A front camera never sees the floor above its horizon.
    auv_camera front;
    auv_camera_default_front(&front);
    assert_false(auv_camera_floor_point(&front, 640, 480, v.pos, 0.0, -kDepth, 319.5, 100, w));
    assert_true(auv_camera_floor_point(&front, 640, 480, v.pos, 0.0, -kDepth, 319.5, 400, w));

    // Round trips, with a tilted, offset camera and a half-size image.
    cv::RNG rng(3);
    for (int i = 0; i < 200; i++) {
        auv_camera c;
        auv_camera_default_down(&c);
        c.pitch += rng.uniform(-0.3, 0.3);
        c.roll = rng.uniform(-0.2, 0.2);
        c.yaw = rng.uniform(-0.5, 0.5);
        c.offset[0] = 0.3;
        c.offset[2] = -0.1;
        double pos[3] = {rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), -rng.uniform(0.5, 3.0)};
        double heading = rng.uniform(-M_PI, M_PI);
        double u = rng.uniform(0.0, 320.0), vv = rng.uniform(0.0, 240.0), px[2];
        assert_true(auv_camera_floor_point(&c, 320, 240, pos, heading, -kDepth, u, vv, w));
        assert_true(auv_camera_project(&c, 320, 240, pos, heading, w, px));
        assert_true(std::fabs(px[0] - u) < 1e-6 && std::fabs(px[1] - vv) < 1e-6);
    }
}

// One bin at several rotations and altitudes: its centre, corners, angle, and
// its position in the world and relative to the vehicle.
void one_bin(void **)
{
    const double altitudes[] = {1.4, 2.2, 3.2};
    const double yaws[] = {0.0, 0.5, 1.2, M_PI / 2, 2.4};
    auv_bin_params p = params();
    for (double alt : altitudes)
        for (double yaw : yaws) {
            auv_pool pool = pool_around();
            add_bin(pool, 0.15, -0.1, yaw);
            View v = down_view(alt, 0.7);
            cv::Mat img = render(pool, v);
            std::vector<auv_bin> found = auv::vision::find_bins(img, p);
            if (found.size() != 1)
                fail_msg("altitude %.1f yaw %.2f: %zu bins", alt, yaw, found.size());
            expect_bin(found, pool.bins[0], v, 1.5, 4.0);
            auv_bins_locate(found.data(), 1, &v.cam, img.cols, img.rows, v.pos, v.heading, alt);
            const auv_bin &b = found[0];
            assert_true(b.has_position);
            assert_true(std::hypot(b.position_world[0] - 0.15, b.position_world[1] + 0.1) < 0.02);
            assert_true(std::fabs(b.position_world[2] + kDepth) < 1e-9);
            // Relative to the vehicle: the same offset turned by -heading.
            double c = std::cos(v.heading), s = std::sin(v.heading);
            assert_true(std::fabs(b.position_vehicle[0] - (c * 0.15 + s * -0.1)) < 0.02);
            assert_true(std::fabs(b.position_vehicle[1] - (-s * 0.15 + c * -0.1)) < 0.02);
            assert_true(std::fabs(b.position_vehicle[2] + alt) < 1e-9);
        }
}

// The simulator's coarser floor texture (1 cm), magnified when the camera is low.
void one_bin_from_the_simulators_texture(void **)
{
    auv_bin_params p = params();
    for (double alt : {0.9, 1.5, 2.5}) {
        auv_pool pool = pool_around();
        add_bin(pool, -0.1, 0.05, 0.9);
        View v = down_view(alt, -0.3);
        std::vector<auv_bin> found = auv::vision::find_bins(render(pool, v, 0.3, 3, 0.01), p);
        if (found.size() != 1) fail_msg("altitude %.1f: %zu bins", alt, found.size());
        // Corners within 4 px, or 1.5% of the bin's length when it spans 400 px and more.
        expect_bin(found, pool.bins[0], v, 1.5, std::max(4.0, 6.0 / alt));
    }
}

// Several bins in one frame, one of them half out of view: the others found,
// each once; the half one is not reported (two of its sides are unknown).
void several_bins(void **)
{
    auv_pool pool = pool_around(0.25);
    add_bin(pool, 0.9, 0.8, 0.3);
    add_bin(pool, -0.8, -0.9, 2.0);
    add_bin(pool, 0.9, -1.0, 1.0);
    add_bin(pool, -2.6, 1.6, 0.1);  // across the image's side
    View v = down_view(3.0, 0.0);
    cv::Mat img = render(pool, v, 0.4, 5);
    std::vector<auv_bin> found = auv::vision::find_bins(img, auv_bin_params(params()));
    assert_int_equal(found.size(), 3);
    for (size_t k = 0; k < 3; k++) expect_bin(found, pool.bins[k], v, 1.5, 4.0);
    double corners[4][2], centre[2];
    assert_true(auv::scene::project_bin(v.cam, v.pos, v.heading, -kDepth, pool.bins[3], corners, centre));
    for (const auv_bin &b : found) assert_true(dist(b.center_px, centre) > 50);
    // Sorted best first.
    for (size_t k = 1; k < found.size(); k++) assert_true(found[k - 1].score >= found[k].score);
}

// A bin with a corner out of view: found, the hidden corner where the visible
// sides' lines cross.
void bin_with_a_corner_cut_off(void **)
{
    auv_bin_params p = params();
    View v = down_view(2.0, 0.0);
    // 200 px a metre from 2 m, image top +x: one corner 40 px above the image.
    auv_pool pool = pool_around();
    add_bin(pool, 0.85, -0.3, 0.6);
    double corners[4][2], centre[2];
    assert_true(auv::scene::project_bin(v.cam, v.pos, v.heading, -kDepth, pool.bins[0], corners, centre));
    int outside = 0;
    for (auto &k : corners) outside += k[1] < 0;
    assert_int_equal(outside, 1);
    std::vector<auv_bin> found = auv::vision::find_bins(render(pool, v), p);
    assert_int_equal(found.size(), 1);
    expect_bin(found, pool.bins[0], v, 2.0, 5.0);
}

// Tiles alone, at every altitude and tile size, bright and dim, never make a bin.
void tiles_are_not_bins(void **)
{
    auv_bin_params p = params();
    const double tiles[] = {0.15, 0.2, 0.3, 0.5};
    const double altitudes[] = {0.8, 1.5, 2.5, 3.5};
    for (double tile : tiles)
        for (double alt : altitudes)
            for (double exposure : {0.6, 1.1}) {
                auv_pool pool = pool_around(tile);
                View v = down_view(alt, 0.4);
                auv::scene::Renderer r(pool, 0.004, 9);
                auv::scene::Look look;
                look.exposure = exposure;
                look.caustics = 0.5;
                look.light_gradient = 0.6;
                cv::Mat img = r.render(v.cam, v.pos, v.heading, look);
                if (!auv::vision::find_bins(img, p).empty())
                    fail_msg("tiles %.2f m at %.1f m became a bin", tile, alt);
                if (!auv::vision::find_bins_baseline(img, p).empty())
                    fail_msg("baseline: tiles %.2f m at %.1f m became a bin", tile, alt);
            }
}

// Dark shapes that are not bins: a black square with a white border (wrong
// shape), a black rectangle with no border (no contrast around it), a grey
// rectangle in a white border (not dark), a black disc.
void other_shapes_are_not_bins(void **)
{
    auv_pool pool = pool_around();
    View v = down_view(2.0, 0.0);
    cv::Mat base = render(pool, v, 0.1, 2);
    auv_bin_params p = params();
    struct Case {
        const char *what;
        cv::Scalar interior;
        cv::Size2f outer, inner;
    } cases[] = {
        {"black square in a white border", {20, 20, 20}, {150, 150}, {120, 120}},
        {"black rectangle with no border", {20, 20, 20}, {0, 0}, {150, 90}},
        {"grey rectangle in a white border", {150, 150, 150}, {180, 120}, {150, 90}},
    };
    for (const Case &c : cases) {
        cv::Mat img = base.clone();
        if (c.outer.width > 0) fill_rect(img, {320, 240}, c.outer, 20, {240, 240, 240});
        fill_rect(img, {320, 240}, c.inner, 20, c.interior);
        cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
        if (!auv::vision::find_bins(img, p).empty()) fail_msg("%s became a bin", c.what);
    }
    cv::Mat img = base.clone();
    cv::circle(img, {320, 240}, 90, {240, 240, 240}, -1, cv::LINE_AA);
    cv::circle(img, {320, 240}, 70, {20, 20, 20}, -1, cv::LINE_AA);
    assert_true(auv::vision::find_bins(img, p).empty());
    // And the same picture with a bin drawn the same way is found.
    img = base.clone();
    fill_rect(img, {320, 240}, {182, 122}, 20, {240, 240, 240});
    fill_rect(img, {320, 240}, {150, 90}, 20, {20, 20, 20});
    cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
    std::vector<auv_bin> found = auv::vision::find_bins(img, p);
    assert_int_equal(found.size(), 1);
    assert_true(std::hypot(found[0].center_px[0] - 320, found[0].center_px[1] - 240) < 1.0);
    assert_true(std::fabs(found[0].size_px[0] - 182) < 4 && std::fabs(found[0].size_px[1] - 122) < 4);
}

// The trace names the step that dropped each region of an interior's size,
// and changes no detection: a bin is found, a black square in a white border
// fails the bin model (its aspect), a grey rectangle in a white border is too
// bright.
void trace_tells_where_regions_were_lost(void **)
{
    auv_pool pool = pool_around();
    View v = down_view(2.0, 0.0);
    const cv::Mat base = render(pool, v, 0.1, 2);
    struct Case {
        cv::Scalar interior;
        cv::Size2f outer, inner;
        auv::vision::RegionFate fate;
    } cases[] = {
        {{20, 20, 20}, {182, 122}, {150, 90}, auv::vision::RegionFate::FOUND},
        {{20, 20, 20}, {150, 150}, {120, 120}, auv::vision::RegionFate::BIN_MODEL},
        {{150, 150, 150}, {182, 122}, {150, 90}, auv::vision::RegionFate::TOO_BRIGHT},
    };
    for (const Case &c : cases) {
        cv::Mat img = base.clone();
        fill_rect(img, {320, 240}, c.outer, 20, {240, 240, 240});
        fill_rect(img, {320, 240}, c.inner, 20, c.interior);
        cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
        std::vector<auv::vision::RegionTrace> trace;
        std::vector<auv_bin> traced = auv::vision::find_bins(img, params(), &trace);
        assert_int_equal(traced.size(), auv::vision::find_bins(img, params()).size());
        assert_int_equal(traced.size(), c.fate == auv::vision::RegionFate::FOUND ? 1 : 0);
        const double area = double(c.inner.area());
        const auv::vision::RegionTrace *at = nullptr;
        for (const auv::vision::RegionTrace &r : trace)
            if (std::hypot(r.center_px[0] - 320, r.center_px[1] - 240) < 5 && std::fabs(r.pixels - area) < 0.2 * area)
                at = &r;
        if (!at) fail_msg("no region of the interior's size traced at its centre");
        if (at->fate != c.fate)
            fail_msg("the interior was traced as %s, not %s", auv::vision::region_fate_name(at->fate),
                     auv::vision::region_fate_name(c.fate));
    }
}

// A border 4 grey levels brighter than the tiles, under sensor noise of 8
// (render2's white tiles, issue 14): the side-averaged border verification
// still sees it, and the same dark rectangle with no border is still no bin.
void faint_border_on_white_tiles(void **)
{
    auv_pool pool = pool_around();
    View v = down_view(2.0, 0.0);
    cv::Mat base = render(pool, v, 0.0, 0);
    cv::Mat grey;
    cv::cvtColor(base(cv::Rect(160, 120, 320, 240)), grey, cv::COLOR_BGR2GRAY);
    std::vector<uint8_t> levels(grey.begin<uint8_t>(), grey.end<uint8_t>());
    std::nth_element(levels.begin(), levels.begin() + long(levels.size() * 3 / 4), levels.end());
    const double tile = levels[levels.size() * 3 / 4];  // a tile's level, grout left out
    auto draw = [&](bool border) {
        cv::Mat img = base.clone();
        if (border) fill_rect(img, {320, 240}, {182, 122}, 20, cv::Scalar::all(tile + 4));
        fill_rect(img, {320, 240}, {150, 90}, 20, cv::Scalar::all(30));
        cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
        cv::Mat noise(img.size(), CV_16SC3);
        cv::RNG rng(7);
        rng.fill(noise, cv::RNG::NORMAL, 0, 8);
        cv::Mat noisy;
        img.convertTo(noisy, CV_16SC3);
        noisy += noise;
        noisy.convertTo(img, CV_8UC3);
        return img;
    };
    std::vector<auv_bin> found = auv::vision::find_bins(draw(true), params());
    assert_int_equal(found.size(), 1);
    assert_true(std::hypot(found[0].center_px[0] - 320, found[0].center_px[1] - 240) < 2.0);
    if (!auv::vision::find_bins(draw(false), params()).empty())
        fail_msg("a dark rectangle with no border on tiles of level %.0f became a bin", tile);
}

// Grout through the band: a dark rectangle with no border whose surroundings
// are lit brighter (the tiles and their grout alike, a quarter brighter: as
// CLAHE's halo or a patch of light makes them) steps up to a brighter ring as
// a bin's border does, but the ring's grout lines run up to its edge, where a
// bin's white band has none. Found as a bin without the grout check, not with
// it; the same frame with a white band there is a bin either way.
void grout_through_the_band(void **)
{
    auv_pool pool = pool_around();
    View v = down_view(2.0, 0.0);
    const cv::Mat base = render(pool, v, 0.1, 2);
    auto draw = [&](bool band) {
        cv::Mat img = base.clone();
        cv::Mat ring(img.size(), CV_8U, cv::Scalar(0));
        fill_rect(ring, {320, 240}, {182, 122}, 20, cv::Scalar(255));
        if (band) {
            img.setTo(cv::Scalar::all(240), ring);
        } else {
            cv::Mat lit;
            img.convertTo(lit, -1, 1.25);
            lit.copyTo(img, ring);
        }
        fill_rect(img, {320, 240}, {150, 90}, 20, cv::Scalar::all(30));
        cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
        return img;
    };
    auv_bin_params no_grout = params();
    no_grout.max_band_grout = 0;
    if (auv::vision::find_bins(draw(false), no_grout).empty())
        fail_msg("the lit ring passed for no border without the grout check: the test no longer tests it");
    if (!auv::vision::find_bins(draw(false), params()).empty()) fail_msg("a ring of lit tiles became a bin's border");
    for (const auv_bin_params &p : {params(), no_grout}) {
        std::vector<auv_bin> found = auv::vision::find_bins(draw(true), p);
        assert_int_equal(found.size(), 1);
        assert_true(std::hypot(found[0].center_px[0] - 320, found[0].center_px[1] - 240) < 2.0);
    }
}

// Lit specks (the back-scatter of the envelope's particles) inside the
// interior: each is a ring of edge pixels, along some rays wider than
// max_band. A ray that meets the region again beyond such a ring has crossed
// an island, not the boundary, so the specks do not pull boundary points into
// the interior and the sides still cover the boundary.
void lit_specks_inside_the_interior(void **)
{
    auv_pool pool = pool_around();
    View v = down_view(2.0, 0.0);
    cv::Mat img = render(pool, v, 0.1, 2);
    fill_rect(img, {320, 240}, {182, 122}, 20, cv::Scalar::all(240));
    fill_rect(img, {320, 240}, {150, 90}, 20, cv::Scalar::all(30));
    const cv::Point specks[] = {{326, 246}, {300, 222}, {352, 236}, {290, 262}};
    for (const cv::Point &c : specks) cv::circle(img, c, 4, cv::Scalar::all(230), -1, cv::LINE_AA);
    cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
    std::vector<auv_bin> found = auv::vision::find_bins(img, params());
    assert_int_equal(found.size(), 1);
    assert_true(std::hypot(found[0].center_px[0] - 320, found[0].center_px[1] - 240) < 2.0);
    assert_true(std::fabs(found[0].size_px[0] - 182) < 4 && std::fabs(found[0].size_px[1] - 122) < 4);
}

// Dark bars (lane ropes, path markers) against two of a bin's sides, under the
// vehicle's shadow, over white tiles: the interior's ring of edges has gaps
// where a bar meets the border, and through them the interior joins the white
// band and, past its faint outer edge, the floor. The band is a bright ridge
// beside the dark interior, so it parts them (ridge_px); without that the bin
// is lost. The same scene with a borderless patch of the interior's size is
// no bin either way.
void bin_touched_by_dark_bars(void **)
{
    auv_pool with_bin = pool_around(), with_patch = pool_around();
    add_bin(with_bin, 0.1, -0.1, 2.49);
    std::vector<auv::scene::Mark> marks = {{{-0.013, 0.409}, 0.443, 1.39, 0.112, cv::Scalar::all(49)},
                                           {{-0.355, -0.128}, 1.049, 1.12, 0.245, cv::Scalar::all(57)}};
    std::vector<auv::scene::Mark> patch_marks = marks;
    patch_marks.push_back({{0.1, -0.1}, 2.49, 0.75, 0.45, cv::Scalar::all(30)});
    View v = down_view(2.1, 0.0);
    auv::scene::Look look;
    look.noise = 3;
    look.time = 12;
    look.motion_blur = 0.73;
    look.motion_angle = 1.22;
    look.turbidity = 0.16;
    look.shadow = 0.45;
    look.shadow_x = 0.55;
    look.shadow_y = 0.45;
    auto frame = [&](const auv_pool &pool, const std::vector<auv::scene::Mark> &m) {
        auv::scene::Renderer r(pool, 0.004, 5, m, auv::scene::Palette::WHITE);
        return r.render(v.cam, v.pos, v.heading, look);
    };
    auv_bin_params no_ridges = params();
    no_ridges.ridge_px = 0;
    expect_found_only_with(frame(with_bin, marks), frame(with_patch, patch_marks), with_bin.bins[0], v, no_ridges,
                           "the ridges", 3.0, 8.0);
}

// Two frames of lib/scene seen with look from altitude over palette's tiles: a
// bin at yaw, and in its place a borderless patch of its interior's size, the
// marks on the floor in both; truth is the bin as placed in the pool, v the
// view both frames are seen from.
struct TurbidFrames {
    cv::Mat bin, patch;
    auv_pool_bin truth;
    View v;
};

TurbidFrames frames_with(const auv::scene::Look &look, double altitude, auv::scene::Palette palette, double yaw,
                         const std::vector<auv::scene::Mark> &marks = {})
{
    auv_pool with_bin = pool_around(), with_patch = pool_around();
    add_bin(with_bin, 0.1, -0.1, yaw);
    auv::scene::Mark patch{};
    patch.center[0] = 0.1;
    patch.center[1] = -0.1;
    patch.yaw = yaw;
    patch.length = 0.75;
    patch.width = 0.45;
    patch.colour = cv::Scalar(30, 30, 30);
    View v = down_view(altitude, 0.0);
    auto frame = [&](const auv_pool &pool, const std::vector<auv::scene::Mark> &on_floor) {
        auv::scene::Renderer r(pool, 0.004, 5, on_floor, palette);
        return r.render(v.cam, v.pos, v.heading, look);
    };
    std::vector<auv::scene::Mark> patch_marks = marks;
    patch_marks.push_back(patch);
    return {frame(with_bin, marks), frame(with_patch, patch_marks), with_bin.bins[0], v};
}

// Those frames in lib/scene's turbid water (beam attenuation turbidity, 1/m).
TurbidFrames turbid_frames(double turbidity, double altitude, auv::scene::Palette palette, double yaw)
{
    auv::scene::Look look;
    look.turbidity = turbidity;
    look.noise = 3;
    look.time = 12;
    return frames_with(look, altitude, palette, yaw);
}

// Those frames in hazy water under the vehicle's shadow: turbidity at
// altitude over palette's tiles, the light's exposure, a motion blur of
// motion px along angle 0.04 and the shadow (depth, x, y) at time; marks on
// the floor in both.
TurbidFrames shadowed_frames(double turbidity, double altitude, auv::scene::Palette palette, double yaw,
                             double time, double exposure, double motion, const double shadow[3],
                             const std::vector<auv::scene::Mark> &marks = {})
{
    auv::scene::Look look;
    look.turbidity = turbidity;
    look.noise = 3;
    look.time = time;
    look.exposure = exposure;
    look.motion_blur = motion;
    look.motion_angle = 0.04;
    look.shadow = shadow[0];
    look.shadow_x = shadow[1];
    look.shadow_y = shadow[2];
    return frames_with(look, altitude, palette, yaw, marks);
}

// The borderless patch passes for a bin with `without` (the defaults less a
// rule) and not with the defaults; the bin in its place is found with them.
void expect_patch_kept_out_only_by(const TurbidFrames &f, const auv_bin_params &without, const char *rule)
{
    if (auv::vision::find_bins(f.patch, without).empty())
        fail_msg("the patch is no bin without %s either: the test no longer tests it", rule);
    assert_true(auv::vision::find_bins(f.patch, params()).empty());
    std::vector<auv_bin> found = auv::vision::find_bins(f.bin, params());
    assert_int_equal(found.size(), 1);
    expect_bin(found, f.truth, f.v, 4.0, 12.0);
}

// Those frames at yaw 0.3: the bin found by the defaults but not with
// `without` (the rule turned off), the patch never (expect_found_only_with).
void expect_turbid_bin_needs(double turbidity, double altitude, auv::scene::Palette palette,
                             const auv_bin_params &without, const char *rule)
{
    TurbidFrames f = turbid_frames(turbidity, altitude, palette, 0.3);
    expect_found_only_with(f.bin, f.patch, f.truth, f.v, without, rule, 4.0, 12.0);
}

// A border blurred into its interior's edge (0.9/m, 3 m up, white tiles): the
// forward scatter spreads the band's light over several band widths, so no
// step above the floor is left beside the interior, but the blurred edge leans
// outward where a borderless patch's stays symmetric (min_border_symmetry).
void border_blurred_into_the_edge(void **)
{
    auv_bin_params step_only = params();
    step_only.min_border_symmetry = 0;
    step_only.min_colour_excess = 0;  // lib/scene's white tiles are bluish: the colour shows it too
    step_only.coarse_veil = 2;
    expect_turbid_bin_needs(0.9, 3.0, auv::scene::Palette::WHITE, step_only, "the symmetry");
}

// A black interior lifted by haze (1/m, 3.5 m up, grey tiles): the veil brings
// it above 0.6 of the image's mean, the darkness bound of clear water, so it is
// found only with the bound raised for the frame's veil share
// (haze_dark_ratio). The grey rectangle of other_shapes_are_not_bins, in clear
// water, stays out.
void bin_lifted_by_haze(void **)
{
    auv_bin_params clear_bound = params();
    clear_bound.haze_dark_ratio = clear_bound.max_dark_ratio;
    expect_turbid_bin_needs(1.0, 3.5, auv::scene::Palette::GREY, clear_bound, "the haze's darkness bound");
}

// The symmetry summed over one band from the edge's crossing, not two
// (symmetry_reach): a borderless patch in water of 0.9/m, 3 m up, over mixed
// tiles leans outward in the floor's texture beyond the first band, and passed
// for a bin with two (and the threshold chosen for two, 0.02); the bin beside
// it is found with one.
void symmetry_within_a_band(void **)
{
    TurbidFrames f = turbid_frames(0.9, 3.0, auv::scene::Palette::MIXED, 1.1);
    auv_bin_params two_bands = params();
    two_bands.symmetry_reach = 2;
    two_bands.min_border_symmetry = 0.02;
    expect_patch_kept_out_only_by(f, two_bands, "the reach of one band");
}

// The band's light in colour (min_colour_excess): in turbid water (0.89/m,
// 3 m up) over pale blue tiles, two dark bars beside it and the vehicle's
// shadow on it, the bin's border shows neither a step above the floor nor a
// lean in the grey, but its blurred edge leans out further in red than in
// blue (the white band against the tiles, which reflect red least). The
// borderless patch in its place leans alike in every channel. Seen in grey,
// the bin is lost.
void band_shown_by_its_colour(void **)
{
    const double shadow[3] = {0.46, 0.57, 0.37};
    const std::vector<auv::scene::Mark> bars = {{{-0.270, -0.305}, 2.595, 1.34, 0.051, cv::Scalar::all(54)},
                                                {{-0.031, -0.458}, 3.012, 1.01, 0.067, cv::Scalar::all(50)}};
    TurbidFrames f =
        shadowed_frames(0.891, 3.037, auv::scene::Palette::PALE_BLUE, 2.795, 26.66, 1.05, 0, shadow, bars);
    auv_bin_params grey_only = params();
    grey_only.min_colour_excess = 0;
    expect_found_only_with(f.bin, f.patch, f.truth, f.v, grey_only, "the colour", 4.0, 12.0);
    // A grey frame has no colour to show: the check passes nothing there.
    cv::Mat grey;
    cv::cvtColor(f.bin, grey, cv::COLOR_BGR2GRAY);
    assert_true(auv::vision::find_bins(grey, params()).empty());
}

// The coarse search (step 10, coarse_veil): in hazy water (0.71/m, 3.1 m up)
// over pale blue tiles, under the vehicle's shadow and a motion blur of 3.5
// px, the interior's ring of edges at the working scale has gaps and it leaks
// into the floor; at half that scale the ring closes. The borderless patch in
// its place is no bin either way.
void coarse_search_in_haze(void **)
{
    const double shadow[3] = {0.48, 0.54, 0.42};
    TurbidFrames f = shadowed_frames(0.712, 3.088, auv::scene::Palette::PALE_BLUE, 1.715, 15.25, 1.03, 3.53, shadow);
    auv_bin_params no_coarse = params();
    no_coarse.coarse_veil = 2;
    expect_found_only_with(f.bin, f.patch, f.truth, f.v, no_coarse, "the coarse search", 4.0, 12.0);
}

// The coarse search's bins must show the band's colour (coarse_min_colour):
// a borderless patch in hazy water (0.81/m, 2.9 m up) over pale blue tiles
// passes the step at half the working scale (CLAHE's halo beside it), and is
// no bin with the colour asked; the bin in its place is found.
void coarse_search_asks_the_colour(void **)
{
    const double shadow[3] = {0.24, 0.46, 0.63};
    TurbidFrames f = shadowed_frames(0.813, 2.858, auv::scene::Palette::PALE_BLUE, 1.396, 4.51, 0.90, 0, shadow);
    auv_bin_params colour_unasked = params();
    colour_unasked.coarse_min_colour = 0;
    expect_patch_kept_out_only_by(f, colour_unasked, "the colour");
}

// The baseline finds a plain bin too (it is a real competitor, not a straw man).
void baseline_finds_a_bin(void **)
{
    auv_pool pool = pool_around();
    add_bin(pool, -0.2, 0.3, 0.8);
    View v = down_view(2.0, 0.0);
    cv::Mat img = render(pool, v);
    std::vector<auv_bin> found = auv::vision::find_bins_baseline(img, params());
    assert_int_equal(found.size(), 1);
    expect_bin(found, pool.bins[0], v, 4.0, 8.0);
}

// Grey input and a different scale give the same answer.
void grey_and_full_scale(void **)
{
    auv_pool pool = pool_around();
    add_bin(pool, 0.3, 0.2, 0.4);
    View v = down_view(2.5, 1.0);
    cv::Mat img = render(pool, v), grey;
    cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
    auv_bin_params p = params();
    expect_bin(auv::vision::find_bins(grey, p), pool.bins[0], v, 1.5, 4.0);
    p.scale = 1.0;
    expect_bin(auv::vision::find_bins(img, p), pool.bins[0], v, 1.5, 4.0);
    assert_true(auv::vision::find_bins(cv::Mat(), p).empty());
    // Images too small to hold a bin, at any scale, give none and do not throw.
    for (double scale : {1.0, 0.5, 0.1})
        for (int n : {1, 2, 3, 7}) {
            p.scale = scale;
            assert_true(auv::vision::find_bins(cv::Mat(n, n, CV_8UC3, cv::Scalar(20, 20, 20)), p).empty());
            assert_true(auv::vision::find_bins_baseline(cv::Mat(n, n, CV_8UC1, cv::Scalar(9)), p).empty());
        }
}

// The C side: decode, find, save, encode within a size; bad input refused.
void c_api(void **)
{
    auv_pool pool = pool_around();
    add_bin(pool, 0.0, 0.0, 0.2);
    View v = down_view(2.0, 0.0);
    cv::Mat img = render(pool, v);
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 80});

    auv_image *im = auv_image_decode(jpeg.data(), jpeg.size());
    assert_non_null(im);
    assert_int_equal(auv_image_width(im), 640);
    assert_int_equal(auv_image_height(im), 480);
    assert_int_equal(auv_image_channels(im), 3);
    auv_bin_params p = params();
    auv_bin bins[4];
    assert_int_equal(auv_find_bins(im, &p, bins, 4), 1);
    assert_true(std::hypot(bins[0].center_px[0] - 319.5, bins[0].center_px[1] - 239.5) < 1.5);
    assert_int_equal(auv_find_bins(im, &p, bins, 0), 1);  // counts beyond max

    char err[256];
    std::string path = std::string(getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp") + "/vision_test.png";
    assert_int_equal(auv_image_save(im, path.c_str(), err, sizeof err), 0);
    auv_image *back = auv_image_load(path.c_str());
    assert_non_null(back);
    assert_int_equal(cv::norm(auv::vision::mat(back), auv::vision::mat(im), cv::NORM_INF), 0);
    auv_image_free(back);
    remove(path.c_str());
    assert_int_equal(auv_image_save(im, "/nonexistent-dir/x.jpg", err, sizeof err), -1);
    assert_non_null(strstr(err, "/nonexistent-dir/x.jpg"));
    assert_int_equal(auv_image_save(im, "/tmp/no-extension", err, sizeof err), -1);

    uint8_t *out = nullptr;
    int w = 0, h = 0;
    size_t n = auv_image_encode_jpeg(im, 95, 1u << 20, &out, &w, &h);
    assert_true(n > 0 && w == 640 && h == 480);
    free(out);
    n = auv_image_encode_jpeg(im, 95, 6000, &out, &w, &h);  // forces a lower quality and size
    assert_true(n > 0 && n <= 6000);
    assert_true(w < 640 && h < 480);
    auv_image *small = auv_image_decode(out, n);
    assert_non_null(small);
    assert_int_equal(auv_image_width(small), w);
    auv_image_free(small);
    free(out);
    assert_int_equal(auv_image_encode_jpeg(im, 90, 10, &out, &w, &h), 0);
    assert_null(out);
    auv_image_free(im);

    const uint8_t junk[] = {0xff, 0xd8, 0x00, 0x01, 0x02};
    assert_null(auv_image_decode(junk, sizeof junk));
    assert_null(auv_image_decode(nullptr, 0));
    assert_null(auv_image_load("/nonexistent.jpg"));
    assert_int_equal(auv_find_bins(nullptr, &p, bins, 4), -1);
    const uint8_t grey[4] = {1, 2, 3, 4};
    auv_image *g = auv_image_from_pixels(2, 2, 1, grey, 2);
    assert_non_null(g);
    assert_int_equal(auv_find_bins(g, &p, bins, 4), 0);
    auv_image_free(g);
    assert_null(auv_image_from_pixels(2, 2, 2, grey, 4));
    assert_null(auv_image_from_pixels(2, 2, 1, grey, 1));
}

void params_by_name(void **)
{
    auv_bin_params p = params();
    double v = 0;
    assert_true(auv_bin_params_get(&p, "scale", &v));
    assert_true(v == 0.5);
    assert_int_equal(auv_bin_params_set(&p, "rays", 90.0), 0);
    assert_int_equal(p.rays, 90);
    assert_int_equal(auv_bin_params_set(&p, "min_contrast", 12.5), 0);
    assert_true(p.min_contrast == 12.5);
    assert_int_equal(auv_bin_params_set(&p, "no_such", 1.0), -1);
    assert_false(auv_bin_params_get(&p, "no_such", &v));
    size_t n = 0;
    while (auv_bin_params_name(n)) {
        assert_true(auv_bin_params_get(&p, auv_bin_params_name(n), &v));
        n++;
    }
    assert_int_equal(n, 39);
}

// The renderer is deterministic and draws what it is given where it belongs.
void renderer(void **)
{
    auv_pool pool = pool_around();
    add_bin(pool, 0.0, 0.0, 0.0);
    View v = down_view(2.0, 0.0);
    cv::Mat a = render(pool, v), b = render(pool, v);
    assert_int_equal(cv::norm(a, b, cv::NORM_INF), 0);
    cv::Mat grey;
    cv::cvtColor(a, grey, cv::COLOR_BGR2GRAY);
    // The bin's interior below the camera is dark, the border bright, tiles between.
    assert_true(grey.at<uint8_t>(240, 320) < 60);
    // Border: 0.41 m along the bin (image up at heading 0), 0.04 m inside the outer edge.
    int border_v = int(std::lround(239.5 - 0.415 / 2.0 * 400));
    assert_true(grey.at<uint8_t>(border_v, 320) > 150);
    // At half the size, then enlarged: nearly the same picture, the same bin.
    auv::scene::Renderer sim(pool, 0.01, 5);
    auv::scene::Look look;
    look.noise = 0;
    cv::Mat whole = sim.render(v.cam, v.pos, 0.0, look);
    look.scale = 0.5;
    cv::Mat half = sim.render(v.cam, v.pos, 0.0, look);
    assert_int_equal(half.cols, 640);
    assert_int_equal(half.rows, 480);
    double mean_diff = cv::norm(whole, half, cv::NORM_L1) / double(whole.total() * 3);
    if (mean_diff > 4.0) fail_msg("half-size rendering differs by %.1f grey levels", mean_diff);
    std::vector<auv_bin> found = auv::vision::find_bins(half, params());
    assert_int_equal(found.size(), 1);
    expect_bin(found, pool.bins[0], v, 1.5, 4.0);

    auv_camera front;
    auv_camera_default_front(&front);
    cv::Mat f = auv::scene::Renderer(pool, 0.01, 1).render(front, v.pos, 0.0, auv::scene::Look());
    assert_int_equal(f.cols, 640);
    assert_int_equal(f.rows, 480);
    auv_pool empty{};
    bool threw = false;
    try {
        auv::scene::Renderer bad(empty, 0.01, 1);
    } catch (const std::invalid_argument &) {
        threw = true;
    }
    assert_true(threw);
}

}  // namespace

namespace {

// Frames that are not usable are refused with the reason, before any large
// allocation: a JPEG cut short, one whose header claims a huge picture (the
// fuzzer's 2.4 GB), another size than the frame says, bytes of no image.
void checked_decode(void **)
{
    cv::Mat img(48, 64, CV_8UC3, cv::Scalar(120, 130, 140));
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 80});
    char err[160] = "";
    auv_image *ok = auv_image_decode_checked(jpeg.data(), jpeg.size(), 64, 48, err, sizeof err);
    assert_non_null(ok);
    assert_int_equal(auv_image_width(ok), 64);
    auv_image_free(ok);
    auto refused = [&](const std::vector<uint8_t> &b, int w, int h, const char *why) {
        err[0] = 0;
        auv_image *im = auv_image_decode_checked(b.data(), b.size(), w, h, err, sizeof err);
        if (im) fail_msg("accepted what should be %s", why);
        if (!strstr(err, why)) fail_msg("\"%s\" does not say %s", err, why);
    };
    refused(std::vector<uint8_t>(jpeg.begin(), jpeg.begin() + long(jpeg.size() / 2)), 0, 0, "cut short");
    refused(jpeg, 320, 240, "64x48 pixels where the frame says 320x240");
    refused({'n', 'o', 't', ' ', 'a', 'n', ' ', 'i', 'm', 'a', 'g', 'e'}, 0, 0, "not a JPEG or PNG");
    refused({}, 0, 0, "no bytes");
    // The frame header (SOF0: FF C0, length, precision, height, width) made to claim 60000x40000.
    std::vector<uint8_t> bomb = jpeg;
    for (size_t i = 2; i + 9 < bomb.size(); i++)
        if (bomb[i] == 0xFF && bomb[i + 1] == 0xC0) {
            bomb[i + 5] = 40000 >> 8;
            bomb[i + 6] = 40000 & 0xFF;
            bomb[i + 7] = 60000 >> 8;
            bomb[i + 8] = 60000 & 0xFF;
            break;
        }
    refused(bomb, 0, 0, "60000x40000 pixels in its header");
    std::vector<uint8_t> png;
    cv::imencode(".png", img, png);
    ok = auv_image_decode_checked(png.data(), png.size(), 0, 0, err, sizeof err);
    assert_non_null(ok);
    auv_image_free(ok);
}

}  // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(camera_model),
        cmocka_unit_test(one_bin),
        cmocka_unit_test(one_bin_from_the_simulators_texture),
        cmocka_unit_test(several_bins),
        cmocka_unit_test(bin_with_a_corner_cut_off),
        cmocka_unit_test(tiles_are_not_bins),
        cmocka_unit_test(other_shapes_are_not_bins),
        cmocka_unit_test(trace_tells_where_regions_were_lost),
        cmocka_unit_test(faint_border_on_white_tiles),
        cmocka_unit_test(grout_through_the_band),
        cmocka_unit_test(border_blurred_into_the_edge),
        cmocka_unit_test(bin_lifted_by_haze),
        cmocka_unit_test(symmetry_within_a_band),
        cmocka_unit_test(lit_specks_inside_the_interior),
        cmocka_unit_test(bin_touched_by_dark_bars),
        cmocka_unit_test(baseline_finds_a_bin),
        cmocka_unit_test(grey_and_full_scale),
        cmocka_unit_test(c_api),
        cmocka_unit_test(checked_decode),
        cmocka_unit_test(band_shown_by_its_colour),
        cmocka_unit_test(coarse_search_in_haze),
        cmocka_unit_test(coarse_search_asks_the_colour),
        cmocka_unit_test(params_by_name),
        cmocka_unit_test(renderer),
    };
    return cmocka_run_group_tests(tests, nullptr, nullptr);
}
