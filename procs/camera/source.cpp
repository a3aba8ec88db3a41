// Frame sources: V4L2 devices (v4l2_source.cpp), video files through OpenCV's
// backends, folders of images read in name order.
#include "source.h"
#include "v4l2_source.h"

#include <algorithm>
#include <cmath>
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
    : fps(NAN), brightness(NAN), contrast(NAN), saturation(NAN), hue(NAN), exposure(NAN), gain(NAN),
      white_balance(NAN)
{
}

namespace {

class FileSource : public Source {
public:
    FileSource(std::string path, const PictureSettings &pic, bool loop)
        : path_(std::move(path)), pic_(pic), loop_(loop)
    {
    }

    bool open(std::string *err) override
    {
        bool ok = false;
        try {
            ok = cap_.open(path_);
        } catch (const cv::Exception &e) {
            *err = path_ + ": " + e.err;
            return false;
        }
        if (!ok || !cap_.isOpened()) {
            *err = path_ + ": cannot open the video file";
            return false;
        }
        return true;
    }

    bool read(cv::Mat &frame, std::vector<uint8_t> *encoded, std::string *err) override
    {
        err->clear();
        if (encoded) encoded->clear();
        try {
            if (cap_.read(frame) && !frame.empty()) return true;
            if (loop_ && cap_.set(cv::CAP_PROP_POS_FRAMES, 0) && cap_.read(frame) && !frame.empty())
                return true;
        } catch (const cv::Exception &e) {
            *err = path_ + ": " + e.err;
            return false;
        }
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
    std::string path_;
    PictureSettings pic_;
    bool loop_;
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
    bool read(cv::Mat &frame, std::vector<uint8_t> *encoded, std::string *err) override
    {
        err->clear();
        if (encoded) encoded->clear();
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
    if (device.rfind("/dev/", 0) == 0) return make_v4l2_source(device, pic);
    std::error_code ec;
    if (std::filesystem::is_directory(device, ec)) return std::make_unique<FolderSource>(device, pic, loop);
    return std::make_unique<FileSource>(device, pic, loop);
}
