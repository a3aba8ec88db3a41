// Where a camera's frames come from: a V4L2 device, a video file or a folder of
// images (docs/config/camera.md). The simulator's frames arrive on LCM instead
// and need no source (camera_loop.cpp).
#ifndef AUV_CAMERA_SOURCE_H
#define AUV_CAMERA_SOURCE_H

#include <memory>
#include <string>

#include <opencv2/core.hpp>

// Picture settings; a NaN leaves the device's own value.
struct PictureSettings {
    int width = 0, height = 0;  // 0: the device's
    double fps;
    double brightness, contrast, saturation, hue, exposure, gain;
    PictureSettings();
};

class Source {
public:
    virtual ~Source() = default;
    // Opens the stream; false with a message naming the device in *err.
    virtual bool open(std::string *err) = 0;
    // The next frame; false at the end (*err empty) or on a failure (*err set).
    virtual bool read(cv::Mat &frame, std::string *err) = 0;
    virtual void close() = 0;
    // Frames a second the source runs at (0 when unknown).
    virtual double fps() const = 0;
};

// "/dev/..." a V4L2 device, a folder: its images in name order, anything else a
// video file (or one image). loop: start a file or folder again at its end.
std::unique_ptr<Source> make_source(const std::string &device, const PictureSettings &pic,
                                    bool loop);

#endif
