// Where a camera's frames come from: a V4L2 device (v4l2_source.h), a video file or a folder of
// images (docs/config/camera.md). The simulator's frames arrive on LCM instead
// and need no source (camera_loop.cpp).
#ifndef AUV_CAMERA_SOURCE_H
#define AUV_CAMERA_SOURCE_H

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

// Picture settings; a NaN (or -1, or "") leaves the device's own value. The picture
// settings are 0..1 of each control's own range.
struct PictureSettings {
    int width = 0, height = 0;  // 0: the device's
    std::string pixel_format;   // a V4L2 four-character code ("MJPG", "YUYV", "GREY"); "": MJPG if offered
    double fps;
    double brightness, contrast, saturation, hue, exposure, gain, white_balance;
    int exposure_auto = -1, white_balance_auto = -1;  // 1 automatic, 0 manual, -1 the device's
    PictureSettings();
};

class Source {
public:
    virtual ~Source() = default;
    // Opens the stream; false with a message naming the device in *err.
    virtual bool open(std::string *err) = 0;
    // The next frame; false at the end (*err empty) or on a failure (*err set). A source
    // whose frames come as JPEG (an MJPEG camera) also hands the camera's own bytes in
    // *encoded (when not null), so they go on without being encoded again; else it is cleared.
    virtual bool read(cv::Mat &frame, std::vector<uint8_t> *encoded, std::string *err) = 0;
    virtual void close() = 0;
    // Frames a second the source runs at (0 when unknown).
    virtual double fps() const = 0;
    // A descriptor that becomes readable when the device has captured a frame (-1: none,
    // the source is read only when a frame is wanted). The process watches it and calls
    // on_ready(), so the source always holds the newest frame and the device never waits
    // on a full queue.
    virtual int ready_fd() const { return -1; }
    virtual void on_ready() {}
};

// "/dev/..." a V4L2 device, a folder: its images in name order, anything else a
// video file (or one image). loop: start a file or folder again at its end.
std::unique_ptr<Source> make_source(const std::string &device, const PictureSettings &pic,
                                    bool loop);

#endif
