/* Vision: the camera model and bin detection (docs/vision.md).
 *
 * A bin is a rectangle lying on the pool floor, a black interior inside a white
 * border. The detector finds the black interior as a region of the image bounded
 * by strong gradient (the algorithm of the original description, docs/vision.md),
 * checks its shape and contrast, and reports the whole bin (border included).
 *
 * Frames: the world is x east, y north, z up (surface at z = 0); headings are
 * radians counter-clockwise from +x (as lib/pool). The vehicle frame is x forward,
 * y left, z up. A camera's own frame is OpenCV's: x right, y down, z along the
 * optical axis; pixel (0, 0) is the centre of the top-left pixel.
 *
 * The C part below is what a C process needs (the behavior process's findBins
 * and saveImage, the camera process): an opaque image, the detector's parameters
 * and results as plain structs. The C++ part works on cv::Mat directly.
 */
#ifndef AUV_VISION_H
#define AUV_VISION_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A pinhole camera and where it sits on the vehicle. */
typedef struct {
    int width, height;          /* the image size the intrinsics below are for */
    double fx, fy, cx, cy;      /* pixels */
    double offset[3];           /* optical centre in the vehicle frame, metres */
    double yaw;                 /* mount: turn of the optical axis about the vehicle's z, radians */
    double pitch;               /* mount: optical axis below the vehicle's forward: 0 front, pi/2 down */
    double roll;                /* mount: turn of the image about the optical axis */
} auv_camera;

/* A camera 640x480 with a 77 degree horizontal field, looking straight down
 * (pitch pi/2: the image's top is the vehicle's forward), at the vehicle's origin. */
void auv_camera_default_down(auv_camera *cam);
/* The same looking forward (pitch 0). */
void auv_camera_default_front(auv_camera *cam);

struct auv_config;
/* The model of camera `name` ("front", "down") from its section (frontcam, downcam:
 * calib_width, calib_height, fx, fy, cx, cy, offset, yaw, pitch, roll; docs/config/camera.md),
 * over the defaults above. 0, or -1 with the mistyped or impossible key named in err. */
int auv_camera_load(const struct auv_config *cfg, const char *name, auv_camera *cam, char *err, size_t errlen);

/* The camera's pose in the world for a vehicle at position pos with heading:
 * R (row-major) turns camera-frame vectors into world vectors; centre is the
 * optical centre. */
void auv_camera_pose(const auv_camera *cam, const double pos[3], double heading, double R[9],
                     double centre[3]);
/* Where the ray through pixel (u, v) of an image width x height (the
 * intrinsics are scaled when it differs from cam's size) meets the plane
 * z = floor_z. False when the ray never does. */
bool auv_camera_floor_point(const auv_camera *cam, int width, int height, const double pos[3],
                            double heading, double floor_z, double u, double v, double world[3]);
/* Pixel of a world point in an image width x height; false when behind the camera. */
bool auv_camera_project(const auv_camera *cam, int width, int height, const double pos[3],
                        double heading, const double world[3], double px[2]);

/* Parameters of the bin detector; lengths in pixels are in the input image's pixels. */
typedef struct {
    double scale;            /* the detector works on the image resized by this (0.5: half) */
    double clahe_clip;       /* contrast normalisation: CLAHE's clip limit (0: off) */
    double clahe_tiles;      /* CLAHE's grid: this many tiles across the image's width */
    double smooth;           /* Gaussian sigma before the gradient, input pixels (0: none) */
    double edge_k;           /* edge pixels: gradient magnitude above mean + edge_k * std */
    double min_area;         /* smallest interior region kept, pixels */
    double max_area;         /* largest, as a share of the image */
    int rays;                /* rays of the rotational boundary scan */
    double max_band;         /* widest edge band a ray crosses, pixels */
    double half_level;       /* boundary points where the grey crosses halfway from interior to
                                border, on the grey smoothed by this sigma, input pixels
                                (0: where the gradient peaks, the original step) */
    double min_beyond;       /* a ray stops at another region of at least this many pixels
                                (smaller ones are specks inside the edge band) */
    double merge_px;         /* consecutive boundary segments merge while each point stays
                                within this of the merged segment, pixels */
    double min_coverage;     /* share of the boundary on the four longest segments */
    double coverage_corner_px; /* > 0: that share counts as well every other segment lying on the
                                  quadrilateral the four fit: each point within merge_px of a
                                  side or within this of a corner, input pixels (0: only the four) */
    double min_angle_deg;    /* the candidate's corner angles must lie in [min, max] */
    double max_angle_deg;
    double min_aspect;       /* the interior's long side over its short side, in [min, max] */
    double max_aspect;
    double min_contrast;     /* grey levels the border must be brighter than the interior */
    double min_border_step;  /* grey levels the border must be brighter than the floor beyond */
    double min_border_symmetry; /* a border that fails min_border_step passes when its sides'
                                   profiles lean this far from a blurred plain edge's symmetry
                                   (share of the edge's contrast; 0: not looked for) */
    double symmetry_reach;   /* bands from the edge's half-level crossing over which that
                                symmetry is summed */
    double min_colour_excess; /* a border that fails the step and the symmetry passes when its
                                 sides lean out further in red than in blue by this (shares of
                                 each channel's edge contrast; colour frames; 0: not looked for) */
    double max_peak_bands;   /* in clear water (a veil share under haze_low) the border's brightest
                                point within this many bands of the interior's edge, on most
                                sides (a patch's floor rises beyond: 0: not asked) */
    double max_band_grout;   /* grout through the band: the band's dark dips (grout lines) at
                                most this times the floor's beyond, where the floor shows
                                them (0: not looked at) */
    double min_floor_grout;  /* grey levels the floor's dips must reach for that */
    double border_profiles;  /* 2: that step from each side's profile averaged along it (its
                                brightest point against the floor's median beyond), 1: from
                                single profiles across the sides (the brightest against the
                                brightest), 0: from fixed points halfway across the band */
    double max_dark_ratio;   /* interior mean at most this times the image's mean */
    double haze_dark_ratio;  /* that bound in haze: it rises to this as the frame's veil share
                                (its darkest 0.5% over its median, before normalisation) goes
                                from haze_low to haze_low + 0.2 (max_dark_ratio: no rise) */
    double haze_low;
    double ridge_px;         /* bright ridges (the white band) separate regions: brighter than the
                                pixels this far to either side (input pixels; 0: off) */
    double ridge_step;       /* by more than this (grey levels, normalised), and brighter than
                                an interior may be (max_dark_ratio, in haze haze_dark_ratio) */
    double coarse_veil;      /* a second search at half the working scale in colour frames whose
                                veil share is at least this (above 1: never) */
    double coarse_min_colour; /* that search's bins must show their border's colour excess (as
                                 min_colour_excess) at least this much */
    double min_fill;         /* share of the candidate quadrilateral the region fills */
    double min_cut_score;    /* least score of a bin the image's side cuts (a corner out of view) */
    double bin_length;       /* the bin, metres, border included */
    double bin_width;
    double bin_border;
} auv_bin_params;

/* The defaults for a bin 0.91 m x 0.61 m with a 0.08 m border (docs/vision.md). */
void auv_bin_params_default(auv_bin_params *p);
/* The parameters by name (the fields' names: "scale", "edge_k", ...): so a
 * configuration section or a command line can set any of them. set returns 0,
 * or -1 when there is no such parameter; name(i) is NULL past the last. */
int auv_bin_params_set(auv_bin_params *p, const char *name, double value);
bool auv_bin_params_get(const auv_bin_params *p, const char *name, double *value);
const char *auv_bin_params_name(size_t i);

/* One bin found in an image; the same fields as auv_detection_t. */
typedef struct {
    double center_px[2];      /* the bin's centre (its diagonals' crossing) */
    double corners_px[4][2];  /* outer corners, border included, around the boundary */
    double angle;             /* long side's direction in the image, radians in [-pi/2, pi/2),
                                 from +x towards +y (clockwise on screen) */
    double size_px[2];        /* long and short side, pixels */
    double score;             /* 0..1 */
    bool has_position;        /* the positions below are filled */
    double position_vehicle[3];
    double position_world[3];
} auv_bin;

/* An image held by the library (a cv::Mat inside). */
typedef struct auv_image auv_image;

/* From encoded bytes (JPEG, PNG...); NULL when they do not decode. */
auv_image *auv_image_decode(const uint8_t *data, size_t len);
/* The same, checked: NULL with the reason in err for no bytes, a JPEG cut short
 * (no end-of-image marker: libjpeg would fill the rest with grey and say
 * nothing), bytes that do not decode, an image of no pixels, or one that is not
 * width x height when those are positive (what the frame said it holds). */
auv_image *auv_image_decode_checked(const uint8_t *data, size_t len, int width, int height, char *err,
                                    size_t errlen);
/* From a file; NULL when it cannot be read or decoded. */
auv_image *auv_image_load(const char *path);
/* A copy of raw pixels: channels 1 (grey) or 3 (BGR), rows stride bytes apart. */
auv_image *auv_image_from_pixels(int width, int height, int channels, const uint8_t *data,
                                 size_t stride);
void auv_image_free(auv_image *img);
int auv_image_width(const auv_image *img);
int auv_image_height(const auv_image *img);
int auv_image_channels(const auv_image *img);
/* Writes the image, format from the name's extension (.jpg, .png...). 0, or -1 with
 * a message naming the file in err. */
int auv_image_save(const auv_image *img, const char *path, char *err, size_t errlen);
/* JPEG bytes of the image at quality 1..100, lowered (quality down to 30, then
 * the size halved) until they fit max_bytes. Returns the length written into
 * *out (malloc'd, the caller frees), or 0 when it cannot fit; *width and
 * *height (when not NULL) get the encoded image's size. */
size_t auv_image_encode_jpeg(const auv_image *img, int quality, size_t max_bytes, uint8_t **out,
                             int *width, int *height);

/* Bins in the image: up to max of them into out, best score first. Returns how
 * many were found (which may exceed max), or -1 for an empty image. */
int auv_find_bins(const auv_image *img, const auv_bin_params *p, auv_bin *out, int max);
/* Fills the bins' positions: the vehicle at pos with heading, altitude metres
 * above the floor, the bins' pixels in an image width x height. */
void auv_bins_locate(auv_bin *bins, int n, const auv_camera *cam, int width, int height,
                     const double pos[3], double heading, double altitude);

#ifdef __cplusplus
}

#include <vector>

#include <opencv2/core.hpp>

namespace auv {
namespace vision {

/* The intrinsic matrix for an image width x height (scaled from the camera's own size). */
cv::Matx33d camera_matrix(const auv_camera &cam, int width, int height);

/* The library's image handle around a cv::Mat (shares its pixels). */
auv_image *wrap(const cv::Mat &m);
const cv::Mat &mat(const auv_image *img);

/* What became of a region of an interior's size (min_area and over) in find_bins:
 * the step that dropped it (docs/vision.md, steps 4 to 8), or FOUND when it passed
 * them all. */
enum class RegionFate {
    TOO_LARGE,         /* over max_area: most often the floor, with a leaked interior in it */
    TOO_BRIGHT,        /* the darkness bound */
    NOT_STAR_SHAPED,   /* its centre of mass outside it */
    FEW_RAYS,          /* too few rays gave a boundary point */
    FEW_SIDES,         /* fewer than four segments */
    LOW_COVERAGE,      /* the four longest segments hold too little of the boundary */
    NO_CORNERS,        /* consecutive sides do not cross */
    CORNERS_FAR,       /* a corner far outside the region */
    OUT_OF_VIEW,       /* a cut region's quadrilateral mostly outside the image */
    LOW_FILL,          /* the region fills too little (or too much) of the quadrilateral */
    BIN_MODEL,         /* angles, aspect, contrast or border (the bin model) */
    CLOSED_BY_RIDGES,  /* closed by the bright ridges and passed by the symmetry alone */
    FOUND,
};
/* Its name in words ("bin model", ...). */
const char *region_fate_name(RegionFate fate);
struct RegionTrace {
    double center_px[2];  /* centre of mass, input pixels */
    double pixels;        /* size, input pixels */
    RegionFate fate;
};

/* The project's detector (docs/vision.md). With trace, each region of an
 * interior's size is added to it with its fate (for the benchmark's account of
 * where bins are lost; the detections are the same either way). With barriers,
 * the working pass's barriers between regions are copied into it: 255 where a
 * pixel is an edge (step 2) or a bright ridge (step 3), 0 elsewhere, at the
 * working scale (p.scale of the image): where a ring has the gap an interior
 * leaked through (auv-vision bins --picture). */
std::vector<auv_bin> find_bins(const cv::Mat &image, const auv_bin_params &p,
                               std::vector<RegionTrace> *trace = nullptr, cv::Mat *barriers = nullptr);
/* The baseline it is measured against: Canny, findContours, approxPolyDP and an
 * angle check, then the same bin model checks as find_bins. */
std::vector<auv_bin> find_bins_baseline(const cv::Mat &image, const auv_bin_params &p);

}  // namespace vision
}  // namespace auv
#endif
#endif
