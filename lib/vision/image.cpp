// The C-callable side: an image handle around cv::Mat and the detector for C
// processes (the camera, the behavior's findBins and saveImage).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "framing/framing.h"
#include "vision/vision.h"

struct auv_image {
    cv::Mat m;
};

namespace auv {
namespace vision {

auv_image *wrap(const cv::Mat &m)
{
    if (m.empty()) return nullptr;
    return new auv_image{m};
}

const cv::Mat &mat(const auv_image *img)
{
    return img->m;
}

}  // namespace vision
}  // namespace auv

namespace {

// OpenCV reports unreadable or unwritable input by exception; the C side
// turns that into NULL or -1.
template <typename F> auto guarded(F f, decltype(f()) failed) -> decltype(f())
{
    try {
        return f();
    } catch (const cv::Exception &) {
        return failed;
    } catch (const std::bad_alloc &) {
        return failed;
    }
}

}  // namespace

extern "C" {

auv_image *auv_image_decode(const uint8_t *data, size_t len)
{
    if (!data || len == 0) return nullptr;
    return guarded(
        [&]() {
            cv::Mat buf(1, int(len), CV_8U, const_cast<uint8_t *>(data));
            return auv::vision::wrap(cv::imdecode(buf, cv::IMREAD_UNCHANGED));
        },
        static_cast<auv_image *>(nullptr));
}

namespace {

// The most pixels a frame may claim before it is decoded: a header of a few
// bytes can ask for gigabytes (the fuzzer found a 2.4 GB allocation).
const double kMaxDecodePixels = 4096.0 * 4096.0;

// The size a JPEG's frame header (SOFn) declares; false when none is found
// before the scan starts.
bool jpeg_size(const uint8_t *d, size_t len, uint32_t *w, uint32_t *h)
{
    size_t i = 2;
    while (i + 4 <= len) {
        if (d[i] != 0xFF) return false;
        uint8_t m = d[i + 1];
        if (m == 0xFF) {  // fill bytes
            i++;
            continue;
        }
        if (m == 0x01 || (m >= 0xD0 && m <= 0xD8)) {  // markers with no length
            i += 2;
            continue;
        }
        if (m == 0xD9 || m == 0xDA) return false;  // end, or the scan before any frame header
        size_t seg = auv_framing_u16be(d + i + 2);
        bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
        if (sof) {
            if (i + 9 > len) return false;
            *h = auv_framing_u16be(d + i + 5);
            *w = auv_framing_u16be(d + i + 7);
            return true;
        }
        if (seg < 2) return false;
        i += 2 + seg;
    }
    return false;
}

}  // namespace

auv_image *auv_image_decode_checked(const uint8_t *data, size_t len, int width, int height, char *err,
                                    size_t errlen)
{
    if (!data || len == 0) {
        snprintf(err, errlen, "no bytes");
        return nullptr;
    }
    // A JPEG starts with SOI (FF D8) and ends with EOI (FF D9); one cut short
    // decodes, with the missing rows grey.
    if (len >= 2 && data[0] == 0xFF && data[1] == 0xD8) {
        size_t end = len;
        while (end > 2 && data[end - 1] == 0) end--;  // padding after EOI is allowed
        if (end < 4 || data[end - 2] != 0xFF || data[end - 1] != 0xD9) {
            snprintf(err, errlen, "a JPEG cut short (%zu bytes, no end-of-image marker)", len);
            return nullptr;
        }
    }
    // The size the header declares, before anything is allocated for it: only
    // JPEG and PNG are taken (what cameras and the simulator send, what files hold).
    static const uint8_t png[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    uint32_t hw = 0, hh = 0;
    if (len >= 2 && data[0] == 0xFF && data[1] == 0xD8) {
        if (!jpeg_size(data, len, &hw, &hh)) {
            snprintf(err, errlen, "a JPEG with no frame header (%zu bytes)", len);
            return nullptr;
        }
    } else if (len >= 24 && memcmp(data, png, 8) == 0 && memcmp(data + 12, "IHDR", 4) == 0) {
        hw = auv_framing_u32be(data + 16);
        hh = auv_framing_u32be(data + 20);
    } else {
        snprintf(err, errlen, "%zu bytes that are not a JPEG or PNG", len);
        return nullptr;
    }
    if (hw == 0 || hh == 0) {
        snprintf(err, errlen, "an image of no pixels (%ux%u in its header)", hw, hh);
        return nullptr;
    }
    if (double(hw) * double(hh) > kMaxDecodePixels) {
        snprintf(err, errlen, "%ux%u pixels in its header, more than a frame may hold", hw, hh);
        return nullptr;
    }
    if (width > 0 && height > 0 && (hw != uint32_t(width) || hh != uint32_t(height))) {
        snprintf(err, errlen, "%ux%u pixels where the frame says %dx%d", hw, hh, width, height);
        return nullptr;
    }
    auv_image *img = auv_image_decode(data, len);
    if (!img) {
        snprintf(err, errlen, "%zu bytes that do not decode", len);
        return nullptr;
    }
    if (img->m.cols <= 0 || img->m.rows <= 0) {
        snprintf(err, errlen, "an image of no pixels");
        auv_image_free(img);
        return nullptr;
    }
    if (width > 0 && height > 0 && (img->m.cols != width || img->m.rows != height)) {
        snprintf(err, errlen, "%dx%d pixels where the frame says %dx%d", img->m.cols, img->m.rows, width, height);
        auv_image_free(img);
        return nullptr;
    }
    return img;
}

auv_image *auv_image_load(const char *path)
{
    if (!path) return nullptr;
    return guarded([&]() { return auv::vision::wrap(cv::imread(path, cv::IMREAD_UNCHANGED)); },
                   static_cast<auv_image *>(nullptr));
}

auv_image *auv_image_from_pixels(int width, int height, int channels, const uint8_t *data,
                                 size_t stride)
{
    if (!data || width <= 0 || height <= 0 || (channels != 1 && channels != 3)) return nullptr;
    if (stride < size_t(width) * size_t(channels)) return nullptr;
    cv::Mat view(height, width, channels == 1 ? CV_8UC1 : CV_8UC3, const_cast<uint8_t *>(data),
                 stride);
    return auv::vision::wrap(view.clone());
}

void auv_image_free(auv_image *img)
{
    delete img;
}

int auv_image_width(const auv_image *img)
{
    return img ? img->m.cols : 0;
}

int auv_image_height(const auv_image *img)
{
    return img ? img->m.rows : 0;
}

int auv_image_channels(const auv_image *img)
{
    return img ? img->m.channels() : 0;
}

int auv_image_save(const auv_image *img, const char *path, char *err, size_t errlen)
{
    if (!img || !path) {
        snprintf(err, errlen, "saving an image: no image or no file name");
        return -1;
    }
    std::string why;
    bool ok = guarded(
        [&]() {
            try {
                return cv::imwrite(path, img->m);
            } catch (const cv::Exception &e) {
                why = e.err;
                return false;
            }
        },
        false);
    if (!ok) {
        snprintf(err, errlen, "%s: cannot write the image%s%s", path, why.empty() ? "" : ": ",
                 why.c_str());
        return -1;
    }
    return 0;
}

size_t auv_image_encode_jpeg(const auv_image *img, int quality, size_t max_bytes, uint8_t **out,
                             int *width, int *height)
{
    *out = nullptr;
    if (!img || img->m.empty()) return 0;
    return guarded(
        [&]() -> size_t {
            cv::Mat m = img->m;
            int q = std::max(1, std::min(100, quality));
            std::vector<uint8_t> buf;
            // Lower the quality first, then halve the size, until it fits.
            for (int tries = 0; tries < 40; tries++) {
                cv::imencode(".jpg", m, buf, {cv::IMWRITE_JPEG_QUALITY, q});
                if (buf.size() <= max_bytes) break;
                if (q > 30) {
                    q = std::max(30, q - 15);
                } else if (m.cols > 16 && m.rows > 16) {
                    cv::resize(m, m, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
                } else {
                    return 0;
                }
            }
            if (buf.size() > max_bytes) return 0;
            *out = static_cast<uint8_t *>(malloc(buf.size()));
            if (!*out) return 0;
            memcpy(*out, buf.data(), buf.size());
            if (width) *width = m.cols;
            if (height) *height = m.rows;
            return buf.size();
        },
        size_t(0));
}

int auv_find_bins(const auv_image *img, const auv_bin_params *p, auv_bin *out, int max)
{
    if (!img || img->m.empty() || !p) return -1;
    std::vector<auv_bin> bins =
        guarded([&]() { return auv::vision::find_bins(img->m, *p); }, std::vector<auv_bin>());
    for (int i = 0; i < max && i < int(bins.size()); i++) out[i] = bins[size_t(i)];
    return int(bins.size());
}

}  // extern "C"
