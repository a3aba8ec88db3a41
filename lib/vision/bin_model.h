// Inside the vision module: what both bin detectors share once they hold a
// candidate quadrilateral (the bin's black interior), so that they differ only
// in how they find it.
#ifndef AUV_VISION_BIN_MODEL_H
#define AUV_VISION_BIN_MODEL_H

#include <array>
#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

#include "vision/vision.h"

namespace auv {
namespace vision {

using Quad = std::array<cv::Point2d, 4>;

// m's value at (x, y), bilinear between its pixels of type Pixel (uint8_t or
// float), in the arithmetic of Acc (the boundary scan's float, the bin model's
// double: each as it was tuned); 0 where (x, y) has no pixel beyond it either
// way.
template <typename Pixel, typename Acc = float>
Acc bilinear(const cv::Mat &m, double x, double y)
{
    const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= m.cols || y0 + 1 >= m.rows) return 0;
    const Acc fx = Acc(x - x0), fy = Acc(y - y0);
    const Pixel *a = m.ptr<Pixel>(y0), *b = m.ptr<Pixel>(y0 + 1);
    return (a[x0] * (1 - fx) + a[x0 + 1] * fx) * (1 - fy) + (b[x0] * (1 - fx) + b[x0 + 1] * fx) * fy;
}

// A working pixel's position in the input image's pixels (scale: the working
// image's size over the input's; pixel centres at whole numbers in both).
inline cv::Point2d to_input(cv::Point2d work, double scale)
{
    return (work + cv::Point2d(0.5, 0.5)) / scale - cv::Point2d(0.5, 0.5);
}

// The grey image at the detector's working scale. It lives in a buffer of the
// calling thread's, valid until its next call: copy it to keep it longer.
cv::Mat work_image(const cv::Mat &image, double scale);

// [14] The frame's veil share, on the grey before normalisation: its darkest
// 0.5% over its median. Back-scatter lays a veil over every pixel; the
// darkest things in view (a bin's interior, grout, shadows) then read little
// more than the veil, the median the veil and the floor. About 0.3-0.5 in
// clear water, 0.65-0.85 in turbid (docs/vision.md, step 4).
double veil_share(const cv::Mat &grey);

// Interior angles of a quadrilateral, degrees; false when it is not convex.
bool quad_angles(const Quad &q, double angles[4]);

// [14] The frame's colour at the working scale, smoothed as the plain grey
// is, made the first time the bin model asks for it: most frames never do.
class ColourPlanes {
public:
    // For a frame (BGR, BGRA or grey): the working image's size and the
    // smoothing's sigma in its pixels. image must outlive the planes' use.
    void reset(const cv::Mat &image, cv::Size size, double sigma);
    bool has_colour() const { return image_ && image_->channels() >= 3; }
    // Blue, green and red, 8-bit, the working size; null for a grey frame.
    const cv::Mat *planes();

private:
    const cv::Mat *image_ = nullptr;
    cv::Size size_;
    double sigma_ = 0;
    bool ready_ = false;
    cv::Mat bgr_, small_, planes_[3];
};

// How a candidate's border showed (docs/vision.md, step 8).
enum class BorderShown { STEP, SYMMETRY, COLOUR };

// Checks the bin model on an interior candidate q (work pixels): convex, corner
// angles, aspect ratio, a dark interior inside a brighter border. Returns the
// score in (0, 1], or 0 when it is not a bin. geometry_score (0..1) is what the
// caller knows of the shape's quality (1 when nothing). plain, when not null,
// is the same image before contrast normalisation (8-bit, the same size), on
// which a border that fails the step is looked for by its symmetry
// (min_border_symmetry); colour, when not null, the frame's colour, in which it
// is looked for last (min_colour_excess). need_colour > 0: the border must show
// in colour at least that much as well, however else it showed (the coarse
// search's candidates). *shown, when given, tells how the border showed. veil
// is the frame's veil share (veil_share): under haze_low the water is clear
// enough that a border's light lies within its band (max_peak_bands).
double bin_model_score(const cv::Mat &grey, const cv::Mat *plain, ColourPlanes *colour, const Quad &q,
                       const auv_bin_params &p, double geometry_score, double veil, double need_colour = 0,
                       BorderShown *shown = nullptr);

// The bin (border included) in the input image's pixels from its interior q in
// work pixels.
auv_bin bin_from_interior(const Quad &q, double score, double scale, const auv_bin_params &p);

// Keeps the best of detections whose centres lie inside one another, best first.
std::vector<auv_bin> best_distinct(std::vector<auv_bin> bins);

}  // namespace vision
}  // namespace auv
#endif
