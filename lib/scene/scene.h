/* The scene renderer: what a camera sees of the pool floor (docs/vision.md,
 * "The scene renderer"). Shared by the simulator (camera frames from the
 * vehicle's pose) and the vision benchmark's generator (labelled frames).
 *
 * The floor of an auv_pool (lib/pool: its extent, depth, tiles, grout and bins)
 * is drawn once into a texture; each frame warps it into the camera's view
 * (lib/vision's camera model), then adds what water and light do: uneven
 * lighting, caustics, haze with distance, blur and noise. Deterministic: the
 * same pool, pose, look and seed give the same image.
 */
#ifndef AUV_SCENE_H
#define AUV_SCENE_H

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "pool/pool.h"
#include "vision/vision.h"

namespace auv {
namespace scene {

/* What changes from frame to frame besides the pose. Zero turns an effect off. */
struct Look {
    double exposure = 1.0;        /* overall gain */
    double light_gradient = 0.2;  /* brightness change across the image, share of the mean */
    double light_angle = 0.0;     /* direction of that change in the image, radians */
    double vignette = 0.25;       /* darkening at the image's corners, share */
    double caustics = 0.2;        /* brightness of the caustic network, share of the mean */
    double time = 0.0;            /* seconds: moves the caustics */
    double visibility = 15.0;     /* metres of water that dim the floor to 1/e (0: clear) */
    double blur = 0.7;            /* Gaussian blur sigma, pixels */
    double noise = 2.0;           /* sensor noise sigma, grey levels */
    uint32_t seed = 1;            /* picks the noise */
    double scale = 1.0;           /* render at this share of the camera's size, then enlarge
                                     (0.5: about three times faster, as soft as blur 0.7) */
    /* Real water (docs/vision.md, "The envelope"). */
    double turbidity = 0.0;       /* beam attenuation of the particles, 1/m, on top of
                                     visibility: the floor's direct light falls as exp(-c range),
                                     part of it arrives again scattered forward (blurred), and the
                                     water's own colour rises as 1 - exp(-c range) */
    cv::Vec3d water_colour{150, 125, 55};  /* BGR the water scatters back (its cast) */
    int specks = 0;               /* backscatter specks (lit particles near the lens) */
    double motion_blur = 0.0;     /* length of a straight motion blur, pixels */
    double motion_angle = 0.0;    /* its direction in the image, radians */
    double shadow = 0.0;          /* depth of a soft shadow (the vehicle's), share of the light */
    double shadow_x = 0.5, shadow_y = 0.5, shadow_radius = 0.2;  /* its centre and radius,
                                                                    shares of the image's width */
};

/* The floor's tiles. */
enum class Palette { WHITE, PALE_BLUE, CYAN, GREY, MIXED };
/* By name ("white", "pale_blue", "cyan", "grey", "mixed"); false for another name. */
bool palette_from_name(const char *name, Palette *out);
const char *palette_name(Palette p);

/* Something else painted or lying on the floor, drawn under the bins: a lane
 * line, a drain, a sheet (the benchmark's distractors). */
struct Mark {
    double center[2];   /* world x, y */
    double yaw;         /* direction of its length, radians from +x */
    double length, width;
    cv::Scalar colour;  /* BGR */
};

class Renderer {
public:
    /* Draws the pool's floor at resolution metres a texel, with the marks;
     * seed varies the tiles' shades. Throws std::invalid_argument for a pool
     * with no area or a texture too large (over 64 Mtexels). */
    explicit Renderer(const auv_pool &pool, double resolution = 0.01, uint32_t seed = 1,
                      const std::vector<Mark> &marks = {}, Palette palette = Palette::WHITE);

    /* The camera's view (BGR, cam.width x cam.height) from a vehicle at pos
     * with heading (lib/vision's frames). Safe to call from several threads. */
    cv::Mat render(const auv_camera &cam, const double pos[3], double heading,
                   const Look &look) const;

    double floor_z() const { return floor_z_; }

private:
    cv::Mat texture_;       /* BGR floor, texel (i, j) at world x0 + (i + 0.5) res, y0 + (j + 0.5) res */
    cv::Mat caustic_;       /* the caustic pattern over the floor and a period around, 8-bit */
    cv::Mat noise_up_, noise_down_;  /* a tile of Gaussian noise: its positive and negative parts */
    cv::Mat speck_;         /* one backscatter speck, a soft bright disc */
    double x0_, y0_, resolution_, floor_z_;
};

/* A bin's outer corners (around its boundary) and centre in the image of the
 * camera; false when one of them is behind the camera. */
bool project_bin(const auv_camera &cam, const double pos[3], double heading, double floor_z,
                 const auv_pool_bin &bin, double corners[4][2], double centre[2]);

}  // namespace scene
}  // namespace auv
#endif
