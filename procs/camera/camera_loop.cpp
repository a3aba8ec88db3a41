// The camera process: sleeps until CAMERA_CMD starts it, then reads frames,
// runs the configured vision on each and publishes FRAME_<NAME> events.
#include "camera_loop.h"

#include <poll.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <opencv2/imgproc.hpp>

#include <auv_heartbeat_t.h>
#include "clock/clock.h"
#include "log/log.h"

namespace {

const int kMaxDetections = 16;

std::string upper(std::string s)
{
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::toupper(c)); });
    return s;
}

std::string key(const Camera *cam, const char *k)
{
    return cam->section + "." + k;
}

double real(Camera *cam, const char *k, double def)
{
    return auv_proc_real(cam->proc, key(cam, k).c_str(), def);
}

void on_frame_timer(auv_proc *p, void *user);
void on_retry(auv_proc *p, void *user);
void on_sim_frame(const lcm_recv_buf_t *, const char *, const auv_frame_event_t *msg, void *user);

int64_t frame_period_us(const Camera *cam)
{
    double fps = cam->rate > 0 && std::isfinite(cam->rate) ? cam->rate : 0;
    if (fps <= 0 && cam->source) fps = cam->source->fps();
    if (!(fps > 0)) fps = cam->default_fps;
    return std::max(int64_t(1000), int64_t(1e6 / std::min(fps, 1000.0)));  // at most 1000 a second
}

void stop_timers(Camera *cam)
{
    if (cam->frame_timer >= 0) auv_proc_remove_timer(cam->proc, cam->frame_timer);
    if (cam->retry_timer >= 0) auv_proc_remove_timer(cam->proc, cam->retry_timer);
    cam->frame_timer = cam->retry_timer = -1;
}

void on_source_ready(auv_proc *, int, short, void *user)
{
    static_cast<Camera *>(user)->source->on_ready();
}

void close_source(Camera *cam)
{
    if (cam->watched_fd >= 0) auv_proc_unwatch_fd(cam->proc, cam->watched_fd);
    cam->watched_fd = -1;
    if (cam->source) cam->source->close();
    cam->streaming = false;
}

void release(Camera *cam)
{
    stop_timers(cam);
    if (cam->streaming) close_source(cam);
    if (cam->sim_sub) {
        auv_frame_event_t_unsubscribe(auv_proc_frames_lcm(cam->proc), cam->sim_sub);
        cam->sim_sub = nullptr;
    }
}

// Opens the source; on failure says why, naming the device, and tries again
// after a delay that doubles up to retry_max.
void try_open(Camera *cam)
{
    std::string err;
    if (cam->source->open(&err)) {
        cam->streaming = true;
        auv_backoff_reset(&cam->retry);
        cam->frame_timer = auv_proc_add_timer(cam->proc, frame_period_us(cam), on_frame_timer, cam);
        int fd = cam->source->ready_fd();
        if (fd >= 0 && auv_proc_watch_fd(cam->proc, fd, POLLIN, on_source_ready, cam) == 0) cam->watched_fd = fd;
        if (cam->frame_timer < 0 || (fd >= 0 && cam->watched_fd < 0)) {
            auv_error(cam->name.c_str(), "no timer or watch left for the frames; the camera stays off");
            stop_timers(cam);
            close_source(cam);
            cam->on = false;
            return;
        }
        auv_info("%s: streaming from %s", cam->name.c_str(), cam->device.c_str());
        auv_proc_set_state(cam->proc, AUV_HEARTBEAT_T_STATE_OK, "streaming");
        return;
    }
    (*cam->failures)++;
    int64_t delay = auv_backoff_failed(&cam->retry, auv_clock_now());
    auv_error(cam->device.c_str(), "%s; retrying in %.1f s", err.c_str(), double(delay) * 1e-6);
    auv_proc_set_state(cam->proc, AUV_HEARTBEAT_T_STATE_DEGRADED, "no device");
    cam->retry_timer = auv_proc_add_timer(cam->proc, delay, on_retry, cam);
    if (cam->retry_timer < 0) auv_error(cam->name.c_str(), "no timer left to retry %s", cam->device.c_str());
}

void on_retry(auv_proc *, void *user)
{
    Camera *cam = static_cast<Camera *>(user);
    auv_proc_remove_timer(cam->proc, cam->retry_timer);
    cam->retry_timer = -1;
    if (cam->on && !cam->streaming) try_open(cam);
}

void save_frame(Camera *cam, const uint8_t *jpeg, size_t n)
{
    const char *dir = auv_log_run_dir();
    char path[4096];
    snprintf(path, sizeof path, "%s/%s-%06d.jpg", dir && *dir ? dir : ".", cam->name.c_str(),
             cam->sequence);
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(jpeg, 1, n, f) != n || fclose(f) != 0) {
        auv_error(path, "cannot save the frame: %s", strerror(errno));
        if (f) fclose(f);
    }
}

// One frame: vision, compression, the event, and the saved copy.
// camera_jpeg: the camera's own JPEG of this frame (an MJPEG device), empty if none. It goes
// on as it is when the frame needs no change (colour asked, or grey from a grey camera) and
// fits in an event; else the frame is encoded here.
void publish(Camera *cam, cv::Mat frame, std::vector<uint8_t> &camera_jpeg)
{
    bool as_captured = !camera_jpeg.empty() && camera_jpeg.size() <= cam->max_frame_bytes &&
                       (cam->mode == AUV_CAMERA_CMD_T_MODE_GREY) == (frame.channels() == 1);
    if (cam->mode == AUV_CAMERA_CMD_T_MODE_GREY && frame.channels() != 1)
        cv::cvtColor(frame, frame, frame.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
    else if (cam->mode == AUV_CAMERA_CMD_T_MODE_COLOR && frame.channels() == 1)
        cv::cvtColor(frame, frame, cv::COLOR_GRAY2BGR);

    std::vector<auv_bin> bins;
    int64_t t0 = auv_clock_mono_us();
    if (cam->find_bins) {
        try {
            bins = auv::vision::find_bins(frame, cam->bin_params);
        } catch (const cv::Exception &e) {
            auv_error(cam->name.c_str(), "bin detection failed on frame %d: %s", cam->sequence,
                      e.err.c_str());
        }
        if (bins.size() > size_t(kMaxDetections)) bins.resize(size_t(kMaxDetections));
        const auv_vehicle_state_t &s = cam->state;
        if (cam->have_state && s.heading_valid && s.altitude_valid)
            auv_bins_locate(bins.data(), int(bins.size()), &cam->model, frame.cols, frame.rows,
                            s.position, s.heading, s.altitude);
    }
    double vision_ms = double(auv_clock_mono_us() - t0) / 1000.0;

    uint8_t *jpeg = nullptr;
    int w = frame.cols, h = frame.rows;
    size_t n = 0;
    if (as_captured) {
        n = camera_jpeg.size();
        jpeg = static_cast<uint8_t *>(malloc(n));
        if (jpeg) memcpy(jpeg, camera_jpeg.data(), n);
        else n = 0;
    } else {
        auv_image *img = auv::vision::wrap(frame);
        n = auv_image_encode_jpeg(img, cam->jpeg_quality, cam->max_frame_bytes, &jpeg, &w, &h);
        auv_image_free(img);
    }
    if (n == 0) {
        auv_error(cam->name.c_str(), "frame %d does not compress within %zu bytes; dropped",
                  cam->sequence, cam->max_frame_bytes);
        return;
    }
    // Detections stay in the pixels of the frame as captured, even when the
    // image was shrunk to fit.
    std::vector<auv_detection_t> dets(bins.size());
    std::vector<char> kind(bins.size() * 4);
    for (size_t i = 0; i < bins.size(); i++) {
        const auv_bin &b = bins[i];
        auv_detection_t &d = dets[i];
        memcpy(&kind[i * 4], "bin", 4);
        d.kind = &kind[i * 4];
        memcpy(d.center_px, b.center_px, sizeof d.center_px);
        memcpy(d.corners_px, b.corners_px, sizeof d.corners_px);
        d.angle = b.angle;
        memcpy(d.size_px, b.size_px, sizeof d.size_px);
        d.score = b.score;
        d.has_position = b.has_position;
        memcpy(d.position_vehicle, b.position_vehicle, sizeof d.position_vehicle);
        memcpy(d.position_world, b.position_world, sizeof d.position_world);
    }
    auv_frame_event_t ev{};
    ev.utime = auv_clock_now();
    ev.camera = const_cast<char *>(cam->name.c_str());
    ev.sequence = cam->sequence;
    ev.width = w;
    ev.height = h;
    ev.channels = int8_t(frame.channels());
    ev.encoding = const_cast<char *>("jpeg");
    ev.size = int32_t(n);
    ev.data = jpeg;
    ev.n_detections = int32_t(dets.size());
    ev.detections = dets.data();
    ev.vision_ms = vision_ms;
    auv_frame_event_t_publish(auv_proc_frames_lcm(cam->proc), cam->frame_channel.c_str(), &ev);
    if (cam->save || cam->save_all) save_frame(cam, jpeg, n);
    free(jpeg);
    cam->sequence++;
    (*cam->frames)++;
}

void on_frame_timer(auv_proc *, void *user)
{
    Camera *cam = static_cast<Camera *>(user);
    if (!cam->streaming) return;
    cv::Mat frame;
    std::vector<uint8_t> camera_jpeg;
    std::string err;
    if (cam->source->read(frame, &camera_jpeg, &err)) {
        publish(cam, frame, camera_jpeg);
        return;
    }
    auv_proc_remove_timer(cam->proc, cam->frame_timer);
    cam->frame_timer = -1;
    close_source(cam);
    if (err.empty()) {
        auv_info("%s: end of %s", cam->name.c_str(), cam->device.c_str());
        auv_proc_set_state(cam->proc, AUV_HEARTBEAT_T_STATE_OK, "end of source");
        return;
    }
    // A device that stops giving frames is reopened, with the same backoff.
    (*cam->failures)++;
    auv_error(cam->device.c_str(), "%s; reopening", err.c_str());
    try_open(cam);
}

void on_sim_frame(const lcm_recv_buf_t *, const char *channel, const auv_frame_event_t *msg, void *user)
{
    Camera *cam = static_cast<Camera *>(user);
    if (!cam->on) return;
    // At most the commanded rate (the simulator may render faster).
    if (cam->rate > 0 && cam->last_sim_utime &&
        double(msg->utime - cam->last_sim_utime) < 0.9e6 / cam->rate)
        return;
    char why[160];
    auv_image *img = nullptr;
    if (msg->width <= 0 || msg->height <= 0)
        snprintf(why, sizeof why, "a frame of %dx%d pixels", msg->width, msg->height);
    else
        img = auv_image_decode_checked(msg->data, size_t(std::max(0, msg->size)), msg->width, msg->height, why,
                                       sizeof why);
    if (!img) {
        (*cam->failures)++;
        auv_error(channel, "camera %s: frame %d from the simulator does not decode into a frame (%d bytes of %s): %s; skipped", cam->name.c_str(),
                  msg->sequence, msg->size, msg->encoding ? msg->encoding : "?", why);
        return;
    }
    cam->last_sim_utime = msg->utime;
    cv::Mat frame = auv::vision::mat(img);
    auv_image_free(img);
    std::vector<uint8_t> reencode;  // the simulator's frames are encoded again (its quality, not ours)
    publish(cam, frame, reencode);
}

void start(Camera *cam, const auv_camera_cmd_t *cmd)
{
    cam->mode = cmd->mode;
    cam->save = cmd->save;
    bool rate_changed = cam->rate != cmd->rate;
    cam->rate = cmd->rate;
    if (cam->on) {
        if (rate_changed && cam->frame_timer >= 0)
            auv_proc_set_timer_period(cam->proc, cam->frame_timer, frame_period_us(cam));
        return;
    }
    cam->on = true;
    auv_backoff_reset(&cam->retry);
    auv_log_event("%s camera on (%s, %g frames/s)", cam->name.c_str(),
                  cmd->mode == AUV_CAMERA_CMD_T_MODE_GREY ? "grey" : "colour", cmd->rate);
    if (cam->from_sim) {
        cam->last_sim_utime = 0;
        cam->sim_sub = auv_proc_subscribe_frames(cam->proc, cam->sim_channel.c_str(), on_sim_frame, cam);
        auv_proc_set_state(cam->proc, AUV_HEARTBEAT_T_STATE_OK, "streaming");
        return;
    }
    try_open(cam);
}

void stop(Camera *cam)
{
    if (!cam->on) return;
    cam->on = false;
    release(cam);
    auv_log_event("%s camera off", cam->name.c_str());
    auv_proc_set_state(cam->proc, AUV_HEARTBEAT_T_STATE_OK, "sleeping");
}

// Does what the mission asked, unless the operator said otherwise.
void follow(Camera *cam)
{
    auv_camera_cmd_t want = cam->asked;
    if (cam->override_ == Camera::OPERATOR_OFF) want.mode = AUV_CAMERA_CMD_T_MODE_OFF;
    if (cam->override_ == Camera::OPERATOR_ON && want.mode == AUV_CAMERA_CMD_T_MODE_OFF) {
        want.mode = AUV_CAMERA_CMD_T_MODE_COLOR;
        want.rate = 0;
        want.save = false;
    }
    if (want.mode == AUV_CAMERA_CMD_T_MODE_OFF) stop(cam);
    else start(cam, &want);
}

void on_camera_cmd(const lcm_recv_buf_t *, const char *, const auv_camera_cmd_t *msg, void *user)
{
    Camera *cam = static_cast<Camera *>(user);
    if (!msg->camera || cam->name != msg->camera) return;
    if (msg->mode != AUV_CAMERA_CMD_T_MODE_OFF && msg->mode != AUV_CAMERA_CMD_T_MODE_COLOR &&
        msg->mode != AUV_CAMERA_CMD_T_MODE_GREY) {
        auv_error("CAMERA_CMD", "unknown mode %d for camera %s; ignored", msg->mode, msg->camera);
        return;
    }
    cam->asked = *msg;
    cam->asked.camera = nullptr;  // points into the message
    follow(cam);
}

// COMMAND "cameras" with the argument "[front|down] on|off|mission": authenticated
// (lib/command), then obeyed at once (the camera decides nothing the replay checks).
void on_command(const lcm_recv_buf_t *, const char *, const auv_command_t *msg, void *user)
{
    Camera *cam = static_cast<Camera *>(user);
    if (!msg->name || strcmp(msg->name, "cameras") != 0 || !msg->argument) return;
    std::string arg = msg->argument, which;
    size_t space = arg.find(' ');
    if (space != std::string::npos) {
        which = arg.substr(0, space);
        arg = arg.substr(space + 1);
        if (which != cam->name) return;  // the other camera's (it verifies its own)
    }
    if (!auv_command_accept(cam->commands, msg)) return;
    if (arg == "off") cam->override_ = Camera::OPERATOR_OFF;
    else if (arg == "on") cam->override_ = Camera::OPERATOR_ON;
    else if (arg == "mission") cam->override_ = Camera::FOLLOW_MISSION;
    else {
        auv_error("COMMAND", "cameras \"%s\": expected on, off or mission; ignored", msg->argument);
        return;
    }
    auv_log_event("%s camera: operator says %s (counter %lld)", cam->name.c_str(), arg.c_str(),
                  (long long)msg->counter);
    follow(cam);
}

void on_state(const lcm_recv_buf_t *, const char *, const auv_vehicle_state_t *msg, void *user)
{
    Camera *cam = static_cast<Camera *>(user);
    cam->state = *msg;
    cam->have_state = true;
}

}  // namespace

int camera_init(Camera *cam, auv_proc *proc)
{
    cam->proc = proc;
    cam->name = auv_proc_name(proc);
    if (cam->name != "front" && cam->name != "down") {
        auv_error(nullptr, "the camera is named by --name front or --name down, not %s",
                  cam->name.c_str());
        return -1;
    }
    cam->section = cam->name + "cam";
    cam->frame_channel = "FRAME_" + upper(cam->name);
    cam->sim_channel = "SIM_FRAME_" + upper(cam->name);

    std::string source = auv_proc_string(proc, key(cam, "source").c_str(), "device");
    cam->device = auv_proc_string(proc, key(cam, "device").c_str(), "");
    if (source == "sim") {
        cam->from_sim = true;
        cam->device = cam->sim_channel;
    } else if (source != "device") {
        auv_error(key(cam, "source").c_str(), "is \"%s\"; expected \"device\" or \"sim\"",
                  source.c_str());
        return -1;
    } else if (cam->device.empty()) {
        auv_error(key(cam, "device").c_str(), "missing: a V4L2 device, a video file or a folder of "
                                              "images (or source = \"sim\")");
        return -1;
    }
    PictureSettings &pic = cam->picture;
    pic.width = int(real(cam, "width", 0));
    pic.height = int(real(cam, "height", 0));
    pic.fps = real(cam, "fps", NAN);
    pic.brightness = real(cam, "brightness", NAN);
    pic.contrast = real(cam, "contrast", NAN);
    pic.saturation = real(cam, "saturation", NAN);
    pic.hue = real(cam, "hue", NAN);
    pic.exposure = real(cam, "exposure", NAN);
    pic.gain = real(cam, "gain", NAN);
    pic.white_balance = real(cam, "white_balance", NAN);
    pic.pixel_format = auv_proc_string(proc, key(cam, "pixel_format").c_str(), "");
    // Automatic exposure / white balance: on, off, or (unset) the device's own, unless a
    // manual value is given.
    if (auv_config_has(auv_proc_config(proc), key(cam, "exposure_auto").c_str()))
        pic.exposure_auto = auv_proc_bool(proc, key(cam, "exposure_auto").c_str(), false) ? 1 : 0;
    if (auv_config_has(auv_proc_config(proc), key(cam, "white_balance_auto").c_str()))
        pic.white_balance_auto = auv_proc_bool(proc, key(cam, "white_balance_auto").c_str(), false) ? 1 : 0;
    cam->loop = auv_proc_bool(proc, key(cam, "loop").c_str(), true);
    cam->default_fps = std::isnan(pic.fps) || pic.fps <= 0 ? 10 : pic.fps;
    cam->jpeg_quality = int(real(cam, "jpeg_quality", 80));
    cam->max_frame_bytes = size_t(std::max(1000.0, real(cam, "max_frame_bytes", 60000)));
    cam->save_all = auv_proc_bool(proc, key(cam, "save").c_str(), false);
    std::string vision = auv_proc_string(proc, key(cam, "vision").c_str(), "bins");
    cam->find_bins = vision == "bins";
    if (vision != "bins" && vision != "none") {
        auv_error(key(cam, "vision").c_str(), "is \"%s\"; expected \"bins\" or \"none\"", vision.c_str());
        return -1;
    }
    cam->retry_min = std::max(0.01, real(cam, "retry_min", 0.5));
    cam->retry_max = std::max(cam->retry_min, real(cam, "retry_max", 10));
    auv_backoff_init(&cam->retry, int64_t(cam->retry_min * 1e6), int64_t(cam->retry_max * 1e6));

    auv_bin_params_default(&cam->bin_params);
    for (size_t i = 0; auv_bin_params_name(i); i++) {
        std::string k = std::string("bins.") + auv_bin_params_name(i);
        double v;
        auv_bin_params_get(&cam->bin_params, auv_bin_params_name(i), &v);
        auv_bin_params_set(&cam->bin_params, auv_bin_params_name(i), auv_proc_real(proc, k.c_str(), v));
    }

    char err[256];
    if (auv_camera_load(auv_proc_config(proc), cam->name.c_str(), &cam->model, err, sizeof err) != 0) {
        auv_error(cam->section.c_str(), "%s", err);
        return -1;
    }

    if (!cam->from_sim && auv_proc_replaying(proc)) {
        /* Frames read from a device are not journaled (a run's worth of pictures would be
         * the journal): a replay of the detection takes the simulator's, from the log. */
        auv_error(cam->section.c_str(), "frames from %s are not in the journal: only a camera on the simulator's "
                                        "frames (on LCM) can be replayed", cam->device.c_str());
        return -1;
    }
    if (!cam->from_sim) cam->source = make_source(cam->device, pic, cam->loop);
    cam->frames = auv_proc_counter(proc, "frames");
    cam->failures = auv_proc_counter(proc, "failures");
    cam->cmd_sub = auv_camera_cmd_t_subscribe(auv_proc_lcm(proc), "CAMERA_CMD", on_camera_cmd, cam);
    cam->commands = auv_command_verifier_for(proc);
    cam->command_sub = auv_command_t_subscribe(auv_proc_lcm(proc), "COMMAND", on_command, cam);
    cam->state_sub = auv_vehicle_state_t_subscribe(auv_proc_lcm(proc), "STATE", on_state, cam);
    auv_proc_set_state(proc, AUV_HEARTBEAT_T_STATE_OK, "sleeping");
    auv_info("%s camera: %s %s, frames on %s; sleeping until CAMERA_CMD", cam->name.c_str(),
             cam->from_sim ? "simulator frames on" : "device", cam->device.c_str(),
             cam->frame_channel.c_str());
    return 0;
}

void camera_fini(Camera *cam)
{
    release(cam);
    if (cam->cmd_sub) auv_camera_cmd_t_unsubscribe(auv_proc_lcm(cam->proc), cam->cmd_sub);
    if (cam->state_sub) auv_vehicle_state_t_unsubscribe(auv_proc_lcm(cam->proc), cam->state_sub);
    if (cam->command_sub) auv_command_t_unsubscribe(auv_proc_lcm(cam->proc), cam->command_sub);
    auv_command_verifier_free(cam->commands);
    cam->commands = nullptr;
    cam->command_sub = nullptr;
    cam->cmd_sub = nullptr;
    cam->state_sub = nullptr;
    cam->source.reset();
}
