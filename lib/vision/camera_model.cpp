// The pinhole camera model and its mount on the vehicle.
#include "vision/vision.h"

#include <cmath>

#include <opencv2/core.hpp>

namespace {

void defaults(auv_camera *cam, double pitch)
{
    *cam = auv_camera{};
    cam->width = 640;
    cam->height = 480;
    cam->fx = cam->fy = 400.0;  // 77 degrees across 640 pixels
    cam->cx = 319.5;
    cam->cy = 239.5;
    cam->pitch = pitch;
}

cv::Matx33d rot_z(double a)
{
    double c = std::cos(a), s = std::sin(a);
    return {c, -s, 0, s, c, 0, 0, 0, 1};
}

// Turns camera-frame vectors into vehicle-frame vectors. With no mount
// rotation the camera looks forward: its x (right) is the vehicle's -y, its y
// (down) the vehicle's -z, its z the vehicle's x. Pitch turns the optical axis
// down about the camera's x, roll turns the image about the optical axis.
cv::Matx33d vehicle_from_camera(const auv_camera &cam)
{
    const cv::Matx33d forward(0, 0, 1, -1, 0, 0, 0, -1, 0);
    double cp = std::cos(cam.pitch), sp = std::sin(cam.pitch);
    const cv::Matx33d pitch(1, 0, 0, 0, cp, sp, 0, -sp, cp);
    double cr = std::cos(cam.roll), sr = std::sin(cam.roll);
    const cv::Matx33d roll(cr, -sr, 0, sr, cr, 0, 0, 0, 1);
    return rot_z(cam.yaw) * forward * pitch * roll;
}

}  // namespace

namespace auv {
namespace vision {

cv::Matx33d camera_matrix(const auv_camera &cam, int width, int height)
{
    double sx = cam.width > 0 && width > 0 ? double(width) / cam.width : 1.0;
    double sy = cam.height > 0 && height > 0 ? double(height) / cam.height : 1.0;
    // Pixel centres: a pixel's centre at x in the calibration is at (x + 0.5) * s - 0.5.
    return {cam.fx * sx, 0, (cam.cx + 0.5) * sx - 0.5, 0, cam.fy * sy, (cam.cy + 0.5) * sy - 0.5,
            0, 0, 1};
}

}  // namespace vision
}  // namespace auv

extern "C" {

void auv_camera_default_down(auv_camera *cam)
{
    defaults(cam, M_PI / 2);
}

void auv_camera_default_front(auv_camera *cam)
{
    defaults(cam, 0.0);
}

void auv_camera_pose(const auv_camera *cam, const double pos[3], double heading, double R[9],
                     double centre[3])
{
    cv::Matx33d world_from_vehicle = rot_z(heading);
    cv::Matx33d wc = world_from_vehicle * vehicle_from_camera(*cam);
    for (int i = 0; i < 9; i++) R[i] = wc.val[i];
    cv::Vec3d off = world_from_vehicle * cv::Vec3d(cam->offset[0], cam->offset[1], cam->offset[2]);
    for (int i = 0; i < 3; i++) centre[i] = pos[i] + off[i];
}

bool auv_camera_floor_point(const auv_camera *cam, int width, int height, const double pos[3],
                            double heading, double floor_z, double u, double v, double world[3])
{
    double R[9], c[3];
    auv_camera_pose(cam, pos, heading, R, c);
    cv::Matx33d K = auv::vision::camera_matrix(*cam, width, height);
    cv::Vec3d ray_cam((u - K(0, 2)) / K(0, 0), (v - K(1, 2)) / K(1, 1), 1.0);
    cv::Vec3d d = cv::Matx33d(R) * ray_cam;
    if (std::fabs(d[2]) < 1e-12) return false;
    double t = (floor_z - c[2]) / d[2];
    if (t <= 0) return false;
    for (int i = 0; i < 3; i++) world[i] = c[i] + t * d[i];
    return true;
}

bool auv_camera_project(const auv_camera *cam, int width, int height, const double pos[3],
                        double heading, const double world[3], double px[2])
{
    double R[9], c[3];
    auv_camera_pose(cam, pos, heading, R, c);
    cv::Vec3d p = cv::Matx33d(R).t() * cv::Vec3d(world[0] - c[0], world[1] - c[1], world[2] - c[2]);
    if (p[2] <= 1e-9) return false;
    cv::Matx33d K = auv::vision::camera_matrix(*cam, width, height);
    px[0] = K(0, 0) * p[0] / p[2] + K(0, 2);
    px[1] = K(1, 1) * p[1] / p[2] + K(1, 2);
    return true;
}

void auv_bins_locate(auv_bin *bins, int n, const auv_camera *cam, int width, int height,
                     const double pos[3], double heading, double altitude)
{
    double floor_z = pos[2] - altitude;
    cv::Matx33d vehicle_from_world = rot_z(heading).t();
    for (int i = 0; i < n; i++) {
        auv_bin &b = bins[i];
        b.has_position = auv_camera_floor_point(cam, width, height, pos, heading, floor_z,
                                                b.center_px[0], b.center_px[1], b.position_world);
        if (!b.has_position) continue;
        cv::Vec3d rel = vehicle_from_world * cv::Vec3d(b.position_world[0] - pos[0],
                                                       b.position_world[1] - pos[1],
                                                       b.position_world[2] - pos[2]);
        for (int k = 0; k < 3; k++) b.position_vehicle[k] = rel[k];
    }
}

}  // extern "C"
