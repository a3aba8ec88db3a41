// The camera process's state: its configuration, its source, and what a
// CAMERA_CMD has asked of it (docs/config/camera.md, docs/protocols/sim-camera.md).
#ifndef AUV_CAMERA_CAMERA_LOOP_H
#define AUV_CAMERA_CAMERA_LOOP_H

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include <auv_camera_cmd_t.h>
#include <auv_frame_event_t.h>
#include <auv_vehicle_state_t.h>
#include "backoff/backoff.h"
#include "command/command.h"
#include "proc/proc.h"
#include "source.h"
#include "vision/vision.h"

struct Camera {
    auv_proc *proc = nullptr;
    // Configuration.
    std::string name;         // "front", "down": CAMERA_CMD's camera, FRAME_<NAME>
    std::string section;      // "<name>cam"
    std::string device;       // V4L2 device, video file or folder; empty with the simulator
    bool from_sim = false;    // frames from SIM_FRAME_<NAME> (docs/protocols/sim-camera.md)
    std::string frame_channel, sim_channel;
    PictureSettings picture;
    bool loop = true;
    double default_fps = 10;
    int jpeg_quality = 80;
    size_t max_frame_bytes = 60000;
    bool save_all = false;
    bool find_bins = true;
    auv_bin_params bin_params{};
    auv_camera model{};
    double retry_min = 0.5, retry_max = 10;

    // What the mission's last CAMERA_CMD asked, and the operator's override of it
    // (COMMAND "cameras": off keeps the camera off, on keeps it on, mission hands it back).
    auv_camera_cmd_t asked{};
    enum { FOLLOW_MISSION, OPERATOR_OFF, OPERATOR_ON } override_ = FOLLOW_MISSION;
    auv_command_verifier *commands = nullptr;
    auv_command_t_subscription_t *command_sub = nullptr;

    // What the camera is doing.
    bool on = false;
    int8_t mode = AUV_CAMERA_CMD_T_MODE_OFF;
    double rate = 0;
    bool save = false;

    std::unique_ptr<Source> source;
    bool streaming = false;
    int watched_fd = -1;      // the source's ready_fd() while streaming, -1 none
    int frame_timer = -1, retry_timer = -1;
    auv_backoff retry{};  // between attempts to open the source (clock time)
    int32_t sequence = 0;
    int64_t last_sim_utime = 0;
    auv_frame_event_t_subscription_t *sim_sub = nullptr;
    auv_camera_cmd_t_subscription_t *cmd_sub = nullptr;
    auv_vehicle_state_t_subscription_t *state_sub = nullptr;

    // The vehicle, for the detections' positions.
    bool have_state = false;
    auv_vehicle_state_t state{};

    int64_t *frames = nullptr, *failures = nullptr;
};

// Reads the configuration and subscribes CAMERA_CMD and STATE. 0, or -1 after
// reporting what is wrong.
int camera_init(Camera *cam, auv_proc *proc);
void camera_fini(Camera *cam);

#endif
