// A V4L2 capture device as a frame source, through the kernel's own interface
// (v4l2_source.cpp; docs/config/camera.md).
#ifndef AUV_CAMERA_V4L2_SOURCE_H
#define AUV_CAMERA_V4L2_SOURCE_H

#include <memory>
#include <string>

#include "source.h"

std::unique_ptr<Source> make_v4l2_source(const std::string &device, const PictureSettings &pic);

#endif
