/* libFuzzer: the frame decoder (auv_image_decode_checked: JPEG, PNG and what
 * else OpenCV reads) and both bin detectors on whatever it decodes, as the camera
 * process runs them on a frame from the simulator or a file. */
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include <opencv2/core.hpp>

#include "vision/vision.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static bool once = [] {
        cv::setNumThreads(1);
        return true;
    }();
    (void)once;
    char err[160];
    // The first two bytes, when there are more, the size the frame claims (0: any).
    int w = size > 2 ? (data[0] % 4 == 0 ? 0 : 64 * (data[0] % 11)) : 0;
    int h = size > 2 ? (data[1] % 4 == 0 ? 0 : 48 * (data[1] % 11)) : 0;
    auv_image *img = auv_image_decode_checked(data, size, w, h, err, sizeof err);
    if (!img) {
        if (!err[0]) abort();  // a refusal always says why
        return 0;
    }
    const cv::Mat &m = auv::vision::mat(img);
    if (m.empty() || m.cols <= 0 || m.rows <= 0) abort();
    // Detection is linear in the pixels; a picture that large says nothing new.
    if (size_t(m.cols) * size_t(m.rows) <= 1024 * 1024) {
        auv_bin_params p;
        auv_bin_params_default(&p);
        auv_bin bins[8];
        int n = auv_find_bins(img, &p, bins, 8);
        if (n < 0) abort();
        for (int i = 0; i < n && i < 8; i++)
            if (!(bins[i].score > 0 && bins[i].score <= 1)) abort();
        try {
            // The trace changes no detection.
            std::vector<auv::vision::RegionTrace> trace;
            if (auv::vision::find_bins(m, p, &trace).size() != size_t(n)) abort();
            (void)auv::vision::find_bins_baseline(m, p);
        } catch (const cv::Exception &) {
        }
    }
    auv_image_free(img);
    return 0;
}
