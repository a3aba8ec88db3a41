// The baseline detector: OpenCV's usual square-finding pipeline (Canny, a
// dilation to close gaps, findContours, approxPolyDP, an angle check), its
// quadrilateral moved out to the edge the dilation shrank it from, then the
// same bin model checks as the project's detector, so that the two differ only
// in how they find the interior.
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "vision/bin_model.h"
#include "vision/vision.h"

namespace auv {
namespace vision {

namespace {

// The quadrilateral with each side moved out by d along its normal.
Quad grown(const Quad &q, double d)
{
    double area2 = 0;
    for (size_t i = 0; i < 4; i++) area2 += q[i].cross(q[(i + 1) % 4]);
    cv::Point2d a[4], dir[4];
    for (size_t i = 0; i < 4; i++) {
        cv::Point2d e = q[(i + 1) % 4] - q[i];
        double n = std::hypot(e.x, e.y);
        cv::Point2d out = n > 0 ? (area2 > 0 ? cv::Point2d(e.y, -e.x) : cv::Point2d(-e.y, e.x)) / n
                                : cv::Point2d(0, 0);
        a[i] = q[i] + out * d;
        dir[i] = e;
    }
    Quad g;
    for (size_t i = 0; i < 4; i++) {
        // Side i-1 and side i meet at corner i.
        size_t j = (i + 3) % 4;
        double den = dir[j].cross(dir[i]);
        g[i] = std::fabs(den) < 1e-12 ? q[i] : a[j] + dir[j] * ((a[i] - a[j]).cross(dir[i]) / den);
    }
    return g;
}

}  // namespace

std::vector<auv_bin> find_bins_baseline(const cv::Mat &image, const auv_bin_params &p)
{
    std::vector<auv_bin> found;
    if (image.empty()) return found;
    const double s = p.scale > 0 ? p.scale : 1.0;
    cv::Mat grey = work_image(image, s);
    // Kept between frames, as the project's detector keeps its own: the two
    // are timed against each other.
    static thread_local cv::Mat smooth, edges;
    cv::GaussianBlur(grey, smooth, cv::Size(5, 5), 0);
    cv::Canny(smooth, edges, 50, 150, 3, true);
    cv::dilate(edges, edges, cv::Mat());
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(edges, contours, cv::RETR_LIST, cv::CHAIN_APPROX_SIMPLE);

    // The same bin model as the project's detector, its colour included (read
    // on the frame as the baseline reads its grey: not smoothed).
    static thread_local ColourPlanes colour;
    colour.reset(image, grey.size(), 0);
    const double min_area = std::max(16.0, p.min_area * s * s);
    const double max_area = p.max_area * grey.total();
    double veil = -1;  // the frame's veil share, for the bin model: read for the first candidate
    for (const auto &contour : contours) {
        std::vector<cv::Point> poly;
        cv::approxPolyDP(contour, poly, 0.02 * cv::arcLength(contour, true), true);
        if (poly.size() != 4 || !cv::isContourConvex(poly)) continue;
        double area = std::fabs(cv::contourArea(poly));
        if (area < min_area || area > max_area) continue;
        Quad q;
        for (size_t i = 0; i < 4; i++) q[i] = cv::Point2d(poly[i].x, poly[i].y);
        // The hole's contour runs along the inside of the dilated edge: back
        // out to the edge itself. 2 working pixels gave the baseline its best
        // recall on the benchmark (1 to 3 tried).
        q = grown(q, 2.0);
        if (veil < 0) veil = p.max_peak_bands > 0 ? veil_share(grey) : 1.0;
        double score = bin_model_score(grey, &grey, &colour, q, p, 1.0, veil);
        if (score <= 0) continue;
        found.push_back(bin_from_interior(q, score, s, p));
    }
    return best_distinct(found);
}

}  // namespace vision
}  // namespace auv
