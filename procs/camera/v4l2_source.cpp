// A V4L2 capture device read through the kernel's interface itself (memory-mapped
// streaming), so that the camera process decides what OpenCV's backend would decide for
// it: each picture setting mapped from 0..1 onto the control's own range and the value
// the driver granted read back; the size, pixel format and rate the driver granted
// reported; MJPEG frames handed on as the camera's own JPEG; the newest frame on every
// read, never a backlog (docs/config/camera.md).
#include "v4l2_source.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "log/log.h"

namespace {

// ioctl, again when a signal interrupted it.
int xioctl(int fd, unsigned long req, void *arg)
{
    int r;
    do r = ioctl(fd, req, arg);
    while (r < 0 && errno == EINTR);
    return r;
}

std::string fourcc_name(uint32_t f)
{
    char s[5] = {char(f & 0xff), char((f >> 8) & 0xff), char((f >> 16) & 0xff), char((f >> 24) & 0xff), 0};
    return s;
}

struct Buffer {
    void *start = MAP_FAILED;
    size_t length = 0;
};

class V4l2Source : public Source {
public:
    V4l2Source(std::string path, const PictureSettings &pic) : path_(std::move(path)), pic_(pic) {}
    ~V4l2Source() override { close(); }

    bool open(std::string *err) override
    {
        fd_ = ::open(path_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
        if (fd_ < 0)
            return fail(err, std::string(errno == ENOENT ? "no such video device (" : "cannot open the V4L2 device (") +
                                 strerror(errno) + ")");
        v4l2_capability cap{};
        if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0)
            return fail(err, std::string("cannot open the V4L2 device: not a video device (VIDIOC_QUERYCAP: ") +
                                 strerror(errno) + ")");
        uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
        if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING))
            return fail(err, "the device does not capture video by streaming");
        if (!negotiate_format(err) || !start_streaming(err)) return false;
        set_rate();
        apply_controls();
        if (xioctl(fd_, VIDIOC_STREAMON, &type_) < 0)
            return fail(err, std::string("VIDIOC_STREAMON: ") + strerror(errno));
        return true;
    }

    // The newest frame the device has captured and this source has not delivered yet; if
    // there is none, waits for the next (up to three frame periods, at least 1 s).
    bool read(cv::Mat &frame, std::vector<uint8_t> *encoded, std::string *err) override
    {
        err->clear();
        if (encoded) encoded->clear();
        if (!take_ready(err)) return false;
        if (!held_) {
            double wait = std::max(1.0, rate_ > 0 ? 3.0 / rate_ : 0.3);
            pollfd p{fd_, POLLIN, 0};
            if (poll(&p, 1, int(wait * 1000)) == 0) {
                *err = path_ + ": the device gave no frame for " + std::to_string(int(wait)) + " s";
                return false;
            }
            if (!take_ready(err)) return false;
            if (!held_) {
                *err = path_ + ": the device said a frame was ready and gave none";
                return false;
            }
        }
        bool ok = convert(held_buf_, frame, encoded, err);
        requeue(held_buf_);
        held_ = false;
        return ok;
    }

    int ready_fd() const override { return fd_; }

    // Every captured frame is taken from the driver as it comes: the newest is held, the
    // one held before goes back to the driver, so its queue never fills and the frame a
    // read delivers is at most one frame period old.
    void on_ready() override
    {
        std::string err;
        if (!take_ready(&err)) auv_warn(path_.c_str(), "%s", err.c_str());
    }

    void close() override
    {
        held_ = false;
        if (fd_ < 0) return;
        xioctl(fd_, VIDIOC_STREAMOFF, &type_);
        for (auto &b : buffers_)
            if (b.start != MAP_FAILED) munmap(b.start, b.length);
        buffers_.clear();
        ::close(fd_);
        fd_ = -1;
    }

    double fps() const override { return rate_; }

private:
    bool fail(std::string *err, const std::string &why)
    {
        *err = path_ + ": " + why;
        close();
        return false;
    }

    // The format asked for (pixel_format, width, height), else MJPEG when offered (the
    // camera's own JPEG goes on as it is), else YUYV, else GREY; what the driver granted is
    // what counts and is reported.
    bool negotiate_format(std::string *err)
    {
        std::vector<uint32_t> offered;
        for (uint32_t i = 0;; i++) {
            v4l2_fmtdesc d{};
            d.index = i;
            d.type = type_;
            if (xioctl(fd_, VIDIOC_ENUM_FMT, &d) < 0) break;
            offered.push_back(d.pixelformat);
        }
        v4l2_format f{};
        f.type = type_;
        if (xioctl(fd_, VIDIOC_G_FMT, &f) < 0) return fail(err, std::string("VIDIOC_G_FMT: ") + strerror(errno));
        uint32_t want = 0;
        if (!pic_.pixel_format.empty()) {
            if (pic_.pixel_format.size() != 4)
                return fail(err, "pixel_format \"" + pic_.pixel_format + "\" is not a four-character code");
            want = v4l2_fourcc(pic_.pixel_format[0], pic_.pixel_format[1], pic_.pixel_format[2],
                               pic_.pixel_format[3]);
        } else {
            for (uint32_t c : {V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_GREY})
                if (!want && std::find(offered.begin(), offered.end(), c) != offered.end()) want = c;
        }
        if (want) f.fmt.pix.pixelformat = want;
        if (pic_.width > 0) f.fmt.pix.width = uint32_t(pic_.width);
        if (pic_.height > 0) f.fmt.pix.height = uint32_t(pic_.height);
        f.fmt.pix.field = V4L2_FIELD_ANY;
        if (xioctl(fd_, VIDIOC_S_FMT, &f) < 0) return fail(err, std::string("VIDIOC_S_FMT: ") + strerror(errno));
        pixfmt_ = f.fmt.pix.pixelformat;
        width_ = int(f.fmt.pix.width);
        height_ = int(f.fmt.pix.height);
        if (pixfmt_ != V4L2_PIX_FMT_MJPEG && pixfmt_ != V4L2_PIX_FMT_JPEG && pixfmt_ != V4L2_PIX_FMT_YUYV &&
            pixfmt_ != V4L2_PIX_FMT_GREY)
            return fail(err, "the driver granted pixel format " + fourcc_name(pixfmt_) +
                                 "; this process reads MJPG, JPEG, YUYV and GREY");
        auv_info("%s: format %dx%d %s granted (asked %dx%d %s)", path_.c_str(), width_, height_,
                 fourcc_name(pixfmt_).c_str(), pic_.width, pic_.height,
                 want ? fourcc_name(want).c_str() : "the device's");
        if ((pic_.width > 0 && pic_.width != width_) || (pic_.height > 0 && pic_.height != height_) ||
            (want && want != pixfmt_))
            auv_warn(path_.c_str(), "asked for %dx%d %s, the driver granted %dx%d %s", pic_.width, pic_.height,
                     want ? fourcc_name(want).c_str() : "-", width_, height_, fourcc_name(pixfmt_).c_str());
        return true;
    }

    void set_rate()
    {
        v4l2_streamparm p{};
        p.type = type_;
        if (xioctl(fd_, VIDIOC_G_PARM, &p) < 0) return;
        if (!std::isnan(pic_.fps) && pic_.fps > 0 && (p.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
            p.parm.capture.timeperframe.numerator = 1000;
            p.parm.capture.timeperframe.denominator = uint32_t(std::lround(pic_.fps * 1000));
            if (xioctl(fd_, VIDIOC_S_PARM, &p) < 0)
                auv_warn(path_.c_str(), "the device refused a rate of %g frames a second (%s)", pic_.fps,
                         strerror(errno));
        }
        const v4l2_fract &t = p.parm.capture.timeperframe;
        rate_ = t.numerator ? double(t.denominator) / t.numerator : 0;
        auv_info("%s: %g frames a second granted (asked %g)", path_.c_str(), rate_, pic_.fps);
    }

    // A control set from 0..1 of its range (rounded to its step); the granted value read back.
    void set_scaled(const char *name, uint32_t id, double unit)
    {
        if (std::isnan(unit)) return;
        v4l2_queryctrl q{};
        q.id = id;
        if (xioctl(fd_, VIDIOC_QUERYCTRL, &q) < 0 || (q.flags & V4L2_CTRL_FLAG_DISABLED)) {
            auv_warn(path_.c_str(), "the device has no %s control (wanted %g of its range)", name, unit);
            return;
        }
        double u = std::min(1.0, std::max(0.0, unit));
        long step = q.step > 0 ? q.step : 1;
        long value = q.minimum + std::lround(u * double(q.maximum - q.minimum) / double(step)) * step;
        set_raw(name, id, value, &q, unit);
    }

    void set_raw(const char *name, uint32_t id, long value, const v4l2_queryctrl *q, double unit)
    {
        v4l2_control c{};
        c.id = id;
        c.value = int32_t(value);
        if (xioctl(fd_, VIDIOC_S_CTRL, &c) < 0) {
            auv_warn(path_.c_str(), "the device refused %s = %ld (%s)", name, value, strerror(errno));
            return;
        }
        v4l2_control g{};
        g.id = id;
        long granted = xioctl(fd_, VIDIOC_G_CTRL, &g) == 0 ? g.value : value;
        if (q && !std::isnan(unit))
            auv_info("%s: %s %g of %d..%d -> %ld, granted %ld", path_.c_str(), name, unit, q->minimum, q->maximum,
                     value, granted);
        else
            auv_info("%s: %s %ld, granted %ld", path_.c_str(), name, value, granted);
        if (granted != value)
            auv_warn(path_.c_str(), "%s: asked %ld, the driver granted %ld", name, value, granted);
    }

    bool has_control(uint32_t id)
    {
        v4l2_queryctrl q{};
        q.id = id;
        return xioctl(fd_, VIDIOC_QUERYCTRL, &q) == 0 && !(q.flags & V4L2_CTRL_FLAG_DISABLED);
    }

    void apply_controls()
    {
        set_scaled("brightness", V4L2_CID_BRIGHTNESS, pic_.brightness);
        set_scaled("contrast", V4L2_CID_CONTRAST, pic_.contrast);
        set_scaled("saturation", V4L2_CID_SATURATION, pic_.saturation);
        set_scaled("hue", V4L2_CID_HUE, pic_.hue);
        set_scaled("gain", V4L2_CID_GAIN, pic_.gain);
        // Exposure: automatic, or manual at `exposure` of the absolute range. A UVC camera's
        // "automatic" is its aperture-priority mode; drivers with full auto offer that.
        bool manual_exposure = pic_.exposure_auto == 0 || (pic_.exposure_auto < 0 && !std::isnan(pic_.exposure));
        if (pic_.exposure_auto >= 0 || !std::isnan(pic_.exposure)) {
            if (!has_control(V4L2_CID_EXPOSURE_AUTO)) {
                if (pic_.exposure_auto >= 0)
                    auv_warn(path_.c_str(), "the device has no automatic exposure control");
            } else if (manual_exposure) {
                set_raw("exposure_auto", V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, nullptr, NAN);
            } else {
                v4l2_querymenu m{};
                m.id = V4L2_CID_EXPOSURE_AUTO;
                m.index = V4L2_EXPOSURE_AUTO;
                long mode = xioctl(fd_, VIDIOC_QUERYMENU, &m) == 0 ? V4L2_EXPOSURE_AUTO : V4L2_EXPOSURE_APERTURE_PRIORITY;
                set_raw("exposure_auto", V4L2_CID_EXPOSURE_AUTO, mode, nullptr, NAN);
            }
            if (manual_exposure) set_scaled("exposure", V4L2_CID_EXPOSURE_ABSOLUTE, pic_.exposure);
        }
        bool manual_wb = pic_.white_balance_auto == 0 || (pic_.white_balance_auto < 0 && !std::isnan(pic_.white_balance));
        if (pic_.white_balance_auto >= 0 || !std::isnan(pic_.white_balance)) {
            if (!has_control(V4L2_CID_AUTO_WHITE_BALANCE))
                auv_warn(path_.c_str(), "the device has no automatic white balance control");
            else
                set_raw("white_balance_auto", V4L2_CID_AUTO_WHITE_BALANCE, manual_wb ? 0 : 1, nullptr, NAN);
            if (manual_wb) set_scaled("white_balance", V4L2_CID_WHITE_BALANCE_TEMPERATURE, pic_.white_balance);
        }
    }

    bool start_streaming(std::string *err)
    {
        v4l2_requestbuffers req{};
        req.count = 4;
        req.type = type_;
        req.memory = V4L2_MEMORY_MMAP;
        if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0 || req.count < 2)
            return fail(err, std::string("cannot get streaming buffers (VIDIOC_REQBUFS: ") + strerror(errno) + ")");
        buffers_.resize(req.count);
        for (uint32_t i = 0; i < req.count; i++) {
            v4l2_buffer b{};
            b.type = type_;
            b.memory = V4L2_MEMORY_MMAP;
            b.index = i;
            if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0)
                return fail(err, std::string("VIDIOC_QUERYBUF: ") + strerror(errno));
            buffers_[i].length = b.length;
            buffers_[i].start = mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
            if (buffers_[i].start == MAP_FAILED) return fail(err, std::string("mmap: ") + strerror(errno));
            if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) return fail(err, std::string("VIDIOC_QBUF: ") + strerror(errno));
        }
        return true;
    }

    // Dequeues whatever the driver has ready, keeping the newest in held_buf_.
    bool take_ready(std::string *err)
    {
        for (;;) {
            v4l2_buffer b{};
            b.type = type_;
            b.memory = V4L2_MEMORY_MMAP;
            if (xioctl(fd_, VIDIOC_DQBUF, &b) < 0) {
                if (errno == EAGAIN) return true;
                *err = path_ + ": VIDIOC_DQBUF: " + strerror(errno);
                return false;
            }
            if (held_) requeue(held_buf_);
            held_buf_ = b;
            held_ = true;
        }
    }

    void requeue(v4l2_buffer &b)
    {
        if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) auv_warn(path_.c_str(), "VIDIOC_QBUF: %s", strerror(errno));
    }

    bool convert(const v4l2_buffer &b, cv::Mat &frame, std::vector<uint8_t> *encoded, std::string *err)
    {
        if (b.index >= buffers_.size() || b.bytesused > buffers_[b.index].length) {
            *err = path_ + ": the driver returned a buffer out of range";
            return false;
        }
        const uint8_t *p = static_cast<const uint8_t *>(buffers_[b.index].start);
        size_t n = b.bytesused;
        if (pixfmt_ == V4L2_PIX_FMT_MJPEG || pixfmt_ == V4L2_PIX_FMT_JPEG) {
            std::vector<uint8_t> jpeg(p, p + n);
            try {
                frame = cv::imdecode(jpeg, cv::IMREAD_COLOR);
            } catch (const cv::Exception &) {
                frame.release();
            }
            if (frame.empty()) {
                *err = path_ + ": frame " + std::to_string(b.sequence) + " is not a JPEG that decodes (" +
                       std::to_string(n) + " bytes)";
                return false;
            }
            if (encoded) encoded->swap(jpeg);
            return true;
        }
        size_t need = size_t(width_) * size_t(height_) * (pixfmt_ == V4L2_PIX_FMT_YUYV ? 2 : 1);
        if (n < need) {
            *err = path_ + ": frame " + std::to_string(b.sequence) + " is short (" + std::to_string(n) + " of " +
                   std::to_string(need) + " bytes)";
            return false;
        }
        cv::Mat raw(height_, width_, pixfmt_ == V4L2_PIX_FMT_YUYV ? CV_8UC2 : CV_8UC1, const_cast<uint8_t *>(p));
        if (pixfmt_ == V4L2_PIX_FMT_YUYV)
            cv::cvtColor(raw, frame, cv::COLOR_YUV2BGR_YUYV);
        else
            frame = raw.clone();
        return true;
    }

    std::string path_;
    PictureSettings pic_;
    int fd_ = -1;
    uint32_t type_ = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    uint32_t pixfmt_ = 0;
    int width_ = 0, height_ = 0;
    double rate_ = 0;
    std::vector<Buffer> buffers_;
    v4l2_buffer held_buf_{};  // the newest frame taken from the driver, not delivered yet
    bool held_ = false;
};

}  // namespace

std::unique_ptr<Source> make_v4l2_source(const std::string &device, const PictureSettings &pic)
{
    return std::make_unique<V4l2Source>(device, pic);
}
