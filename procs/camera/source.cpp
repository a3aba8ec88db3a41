// Frame sources: V4L2 through OpenCV's V4L2 backend, video files through
// OpenCV's default backends, folders of images read in name order.
#include "source.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "log/log.h"
#include "vision/vision.h"

PictureSettings::PictureSettings()
    : fps(NAN), brightness(NAN), contrast(NAN), saturation(NAN), hue(NAN), exposure(NAN), gain(NAN)
{
}

namespace {

class CaptureSource : public Source {
public:
    CaptureSource(std::string path, const PictureSettings &pic, bool v4l2, bool loop)
        : path_(std::move(path)), pic_(pic), v4l2_(v4l2), loop_(loop)
    {
    }

    bool open(std::string *err) override
    {
        if (v4l2_) {
            struct stat st;
            if (stat(path_.c_str(), &st) != 0) {
                *err = path_ + ": no such video device (" + strerror(errno) + ")";
                return false;
            }
        }
        bool ok = false;
        try {
            ok = v4l2_ ? cap_.open(path_, cv::CAP_V4L2) : cap_.open(path_);
        } catch (const cv::Exception &e) {
            *err = path_ + ": " + e.err;
            return false;
        }
        if (!ok || !cap_.isOpened()) {
            *err = path_ + (v4l2_ ? ": cannot open the V4L2 device" : ": cannot open the video file");
            return false;
        }
        if (v4l2_) apply_settings();
        return true;
    }

    bool read(cv::Mat &frame, std::string *err) override
    {
        err->clear();
        try {
            if (cap_.read(frame) && !frame.empty()) return true;
            if (!v4l2_ && loop_ && cap_.set(cv::CAP_PROP_POS_FRAMES, 0) && cap_.read(frame) &&
                !frame.empty())
                return true;
        } catch (const cv::Exception &e) {
            *err = path_ + ": " + e.err;
            return false;
        }
        if (v4l2_) *err = path_ + ": the device gave no frame";
        return false;
    }

    void close() override { cap_.release(); }

    double fps() const override
    {
        double f = pic_.fps;
        if (std::isnan(f)) f = cap_.get(cv::CAP_PROP_FPS);
        return f > 0 && f < 1000 ? f : 0;
    }

private:
    // Each configured setting the device does not take is reported once, by name.
    void apply_settings()
    {
        struct {
            const char *name;
            int prop;
            double value;
        } settings[] = {
            {"width", cv::CAP_PROP_FRAME_WIDTH, pic_.width > 0 ? double(pic_.width) : std::nan("")},
            {"height", cv::CAP_PROP_FRAME_HEIGHT, pic_.height > 0 ? double(pic_.height) : std::nan("")},
            {"fps", cv::CAP_PROP_FPS, pic_.fps},
            {"brightness", cv::CAP_PROP_BRIGHTNESS, pic_.brightness},
            {"contrast", cv::CAP_PROP_CONTRAST, pic_.contrast},
            {"saturation", cv::CAP_PROP_SATURATION, pic_.saturation},
            {"hue", cv::CAP_PROP_HUE, pic_.hue},
            {"exposure", cv::CAP_PROP_EXPOSURE, pic_.exposure},
            {"gain", cv::CAP_PROP_GAIN, pic_.gain},
        };
        for (const auto &s : settings) {
            if (std::isnan(s.value)) continue;
            if (!cap_.set(s.prop, s.value))
                auv_warn(path_.c_str(), "the device has no %s setting (wanted %g)", s.name, s.value);
        }
    }

    std::string path_;
    PictureSettings pic_;
    bool v4l2_, loop_;
    cv::VideoCapture cap_;
};

// One image file into frame; the reason it is not usable, or "". JPEG and PNG
// through lib/vision's checked decoder (a JPEG cut short, a header claiming a
// huge picture), the folder's other formats through OpenCV.
std::string decode_file(const std::string &path, cv::Mat &frame)
{
    frame.release();
    std::ifstream in(path, std::ios::binary);
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.good() && !in.eof()) return "cannot be read";
    bool checked = bytes.size() >= 2 && ((bytes[0] == 0xFF && bytes[1] == 0xD8) || bytes[0] == 0x89);
    if (checked) {
        char why[160];
        auv_image *img = auv_image_decode_checked(bytes.data(), bytes.size(), 0, 0, why, sizeof why);
        if (!img) return why;
        frame = auv::vision::mat(img);
        auv_image_free(img);
    } else {
        try {
            frame = cv::imdecode(bytes, cv::IMREAD_COLOR);
        } catch (const cv::Exception &) {
            frame.release();
        }
        if (frame.empty()) return "does not decode";
    }
    if (frame.channels() == 4) cv::cvtColor(frame, frame, cv::COLOR_BGRA2BGR);
    else if (frame.channels() == 1) cv::cvtColor(frame, frame, cv::COLOR_GRAY2BGR);
    return "";
}

class FolderSource : public Source {
public:
    FolderSource(std::string dir, const PictureSettings &pic, bool loop)
        : dir_(std::move(dir)), pic_(pic), loop_(loop)
    {
    }

    bool open(std::string *err) override
    {
        files_.clear();
        next_ = 0;
        std::error_code ec;
        for (const auto &e : std::filesystem::directory_iterator(dir_, ec)) {
            std::string ext = e.path().extension().string();
            std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
            if (ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".bmp" || ext == ".pgm" ||
                ext == ".ppm" || ext == ".tif" || ext == ".tiff")
                files_.push_back(e.path().string());
        }
        if (ec) {
            *err = dir_ + ": cannot read the folder (" + ec.message() + ")";
            return false;
        }
        if (files_.empty()) {
            *err = dir_ + ": no images in the folder";
            return false;
        }
        std::sort(files_.begin(), files_.end());
        return true;
    }

    // An unreadable image is reported by name and skipped.
    bool read(cv::Mat &frame, std::string *err) override
    {
        err->clear();
        for (size_t tries = 0; tries < files_.size(); tries++) {
            if (next_ >= files_.size()) {
                if (!loop_) return false;
                next_ = 0;
            }
            const std::string &f = files_[next_++];
            std::string why = decode_file(f, frame);
            if (why.empty()) return true;
            auv_error(f.c_str(), "cannot read or decode the image (%s); skipped", why.c_str());
        }
        *err = dir_ + ": none of its images can be read";
        return false;
    }

    void close() override { files_.clear(); }

    double fps() const override { return std::isnan(pic_.fps) ? 0 : pic_.fps; }

private:
    std::string dir_;
    PictureSettings pic_;
    bool loop_;
    std::vector<std::string> files_;
    size_t next_ = 0;
};

}  // namespace

std::unique_ptr<Source> make_source(const std::string &device, const PictureSettings &pic, bool loop)
{
    if (device.rfind("/dev/", 0) == 0)
        return std::make_unique<CaptureSource>(device, pic, true, loop);
    std::error_code ec;
    if (std::filesystem::is_directory(device, ec)) return std::make_unique<FolderSource>(device, pic, loop);
    return std::make_unique<CaptureSource>(device, pic, false, loop);
}
