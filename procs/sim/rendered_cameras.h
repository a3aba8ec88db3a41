/* The simulated cameras (docs/protocols/sim-camera.md): while a camera is on
 * (CAMERA_CMD), frames of the pool floor rendered with lib/scene from the
 * vehicle's true pose and the camera model of its configuration section, JPEG
 * in a frame_event_t on SIM_FRAME_FRONT / SIM_FRAME_DOWN. Rendering runs on
 * its own thread, so a slow frame never holds up the dynamics or the devices;
 * a frame falling due while the last is still being drawn is skipped (counted).
 * C interface, so the rest of the simulator stays C. */
#ifndef AUV_SIM_RENDERED_CAMERAS_H
#define AUV_SIM_RENDERED_CAMERAS_H

#include <lcm/lcm.h>
#include <stddef.h>
#include <stdint.h>

#include "config/config.h"
#include "world.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct sim_cameras sim_cameras;

/* Reads the frontcam and downcam models and sim.camera_rate; the floor's texture
 * is drawn when a camera first turns on. NULL with the reason in err. */
sim_cameras *sim_cameras_new(const auv_pool *pool, const auv_config *cfg, uint32_t seed, lcm_t *lcm, char *err,
                             size_t errlen);
void sim_cameras_free(sim_cameras *c);

/* A CAMERA_CMD: camera "front" or "down", mode camera_cmd_t MODE_, rate frames per
 * simulated second (0: sim.camera_rate). An unknown camera is logged and ignored. */
void sim_cameras_command(sim_cameras *c, const char *camera, int mode, double rate);
/* Asks for the frames due at the world's time (utime: its clock time). */
void sim_cameras_update(sim_cameras *c, const sim_world *w, int64_t utime);
/* Frames published and frames skipped since start. */
uint64_t sim_cameras_published(const sim_cameras *c);
uint64_t sim_cameras_skipped(const sim_cameras *c);

/* The share of the camera's size frames are drawn at (sim.camera_scale). */
double sim_cameras_scale(const sim_cameras *c);

/* The benchmark: renders `frames` 640x480 frames of the down camera along a path
 * over the pool, on the calling thread; returns the wall seconds they took. */
double sim_cameras_render_bench(sim_cameras *c, int frames, int *width, int *height);

#ifdef __cplusplus
}
#endif
#endif
