#include "rendered_cameras.h"

#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <cerrno>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <auv_camera_cmd_t.h>
#include <auv_frame_event_t.h>
#include "clock/clock.h"
#include "log/log.h"
extern "C" {
#include "config/config.h"
}
#include "scene/scene.h"
#include "vision/vision.h"

namespace {

enum { FRONT = 0, DOWN = 1, N_CAMERAS = 2 };
const char *const kNames[N_CAMERAS] = {"front", "down"};
const char *const kChannels[N_CAMERAS] = {"SIM_FRAME_FRONT", "SIM_FRAME_DOWN"};
const int kJpegQuality = 90;
const int kRenderNice = 5;
const size_t kMaxFrameBytes = 60000;

struct Camera {
    auv_camera model{};
    bool on = false;
    double period = 0.1;     // simulated seconds between frames
    double next = 0;
    int64_t last_wall_us = 0;  // when its last frame was asked for (the wall-clock cap)
    int32_t sequence = 0;
};

// What one frame needs from the world, copied so the render thread never reads the world.
struct Job {
    bool pending = false;
    double position[3];
    double heading;
    double time;
    int64_t utime;
    int32_t sequence;
};

// The pool's water and light (pool.turbidity, pool.light, pool.water_colour,
// pool.tile_palette: docs/config/sim.md).
struct Water {
    double turbidity = 0;    // beam attenuation, 1/m
    double light = 1;        // ambient scale
    cv::Vec3d colour{150, 125, 55};  // BGR
    auv::scene::Palette palette = auv::scene::Palette::WHITE;
};

// Light that changes over the pool: brighter and dimmer patches, and a light
// gradient from a fixed direction in the world, so it turns with the vehicle.
auv::scene::Look look_at(const double pos[3], double heading, double time, uint32_t seed, double scale,
                         const Water &water)
{
    auv::scene::Look look;
    look.scale = scale;
    look.turbidity = water.turbidity;
    look.water_colour = water.colour;
    look.specks = water.turbidity > 0 ? int(40 * std::min(1.0, water.turbidity)) : 0;
    look.exposure = water.light * (0.9 + 0.15 * std::sin(0.45 * pos[0]) * std::cos(0.35 * pos[1]));
    look.light_gradient = 0.25;
    look.light_angle = 0.8 - heading;
    look.time = time;
    look.seed = seed;
    return look;
}

}  // namespace

struct sim_cameras {
    auv_pool pool;
    uint32_t seed;
    lcm_t *lcm;
    double default_rate;
    double max_wall_rate;    // frames per wall-clock second at most, whatever the warp
    double render_scale;     // lib/scene's Look::scale: the share of the camera's size drawn
    Water water;
    Camera cams[N_CAMERAS];
    std::unique_ptr<auv::scene::Renderer> renderer;

    std::mutex mutex;
    std::condition_variable wake;
    Job jobs[N_CAMERAS];
    bool stopping = false;
    std::thread worker;
    std::atomic<uint64_t> published{0}, skipped{0};

    void run();
    bool draw_floor();
    void render_one(int i, const Job &job);
};

bool sim_cameras::draw_floor()
{
    if (renderer) return true;
    try {
        renderer = std::make_unique<auv::scene::Renderer>(pool, 0.01, seed, std::vector<auv::scene::Mark>{},
                                                          water.palette);
        return true;
    } catch (const std::exception &e) {
        auv_error("cameras", "cannot draw the pool's floor: %s", e.what());
        return false;
    }
}

void sim_cameras::render_one(int i, const Job &job)
{
    const auv_camera &cam = cams[i].model;
    cv::Mat img = renderer->render(cam, job.position, job.heading, look_at(job.position, job.heading, job.time,
                                                                           seed + uint32_t(job.sequence), render_scale, water));
    auv_image *image = auv_image_from_pixels(img.cols, img.rows, 3, img.data, img.step);
    uint8_t *jpeg = nullptr;
    int w = 0, h = 0;
    size_t n = image ? auv_image_encode_jpeg(image, kJpegQuality, kMaxFrameBytes, &jpeg, &w, &h) : 0;
    auv_image_free(image);
    if (!n) {
        auv_warn(kChannels[i], "frame %d does not encode into %zu bytes: skipped", job.sequence, kMaxFrameBytes);
        skipped++;
        return;
    }
    auv_frame_event_t ev;
    std::memset(&ev, 0, sizeof ev);
    ev.utime = job.utime;
    ev.camera = const_cast<char *>(kNames[i]);
    ev.sequence = job.sequence;
    ev.width = w;
    ev.height = h;
    ev.channels = 3;
    ev.encoding = const_cast<char *>("jpeg");
    ev.size = int32_t(n);
    ev.data = jpeg;
    auv_frame_event_t_publish(lcm, kChannels[i], &ev);
    std::free(jpeg);
    published++;
}

void sim_cameras::run()
{
    /* Drawing frames is the simulator's heavy work and stands for no computer of the
     * vehicle's: this thread alone yields (Linux nices a thread), so that the devices
     * it plays (the DAC module's Modbus answers, the serial lines) keep their pace. */
    /* A simulator started in SCHED_FIFO (realtime.sim, so that the world keeps its pace on a
     * loaded machine) passes that on to its threads: this one goes back to the ordinary
     * class first, where nice counts. */
    sched_param normal{};
    normal.sched_priority = 0;
    if (pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal) != 0)
        auv_warn("sim", "cannot put the camera thread back in the ordinary scheduling class");
    if (setpriority(PRIO_PROCESS, (id_t)syscall(SYS_gettid), kRenderNice) != 0)
        auv_warn("sim", "cannot lower the camera thread's priority: %s", std::strerror(errno));
    std::unique_lock<std::mutex> lock(mutex);
    for (;;) {
        wake.wait(lock, [&] { return stopping || jobs[FRONT].pending || jobs[DOWN].pending; });
        if (stopping) return;
        for (int i = 0; i < N_CAMERAS; i++) {
            if (!jobs[i].pending) continue;
            Job job = jobs[i];
            jobs[i].pending = false;
            lock.unlock();
            if (draw_floor()) render_one(i, job);
            lock.lock();
        }
    }
}

sim_cameras *sim_cameras_new(const auv_pool *pool, const auv_config *cfg, uint32_t seed, lcm_t *lcm, char *err,
                             size_t errlen)
{
    auto c = std::make_unique<sim_cameras>();
    c->pool = *pool;
    c->seed = seed;
    c->lcm = lcm;
    for (int i = 0; i < N_CAMERAS; i++)
        if (auv_camera_load(cfg, kNames[i], &c->cams[i].model, err, errlen)) return nullptr;
    double rate = 10;
    if (auv_config_real(cfg, "sim.camera_rate", rate, &rate) == AUV_CONFIG_TYPE || !(rate > 0 && rate <= 1000)) {
        std::snprintf(err, errlen, "sim.camera_rate must be a rate in (0, 1000] frames a second");
        return nullptr;
    }
    c->default_rate = rate;
    double wall_rate = 30;
    if (auv_config_real(cfg, "sim.camera_max_wall_rate", wall_rate, &wall_rate) == AUV_CONFIG_TYPE ||
        !(wall_rate > 0 && wall_rate <= 1000)) {
        std::snprintf(err, errlen, "sim.camera_max_wall_rate must be a rate in (0, 1000] frames a wall second");
        return nullptr;
    }
    c->max_wall_rate = wall_rate;
    double scale = 0.5;
    if (auv_config_real(cfg, "sim.camera_scale", scale, &scale) == AUV_CONFIG_TYPE || !(scale >= 0.1 && scale <= 1)) {
        std::snprintf(err, errlen, "sim.camera_scale must be a share of the image in [0.1, 1]");
        return nullptr;
    }
    c->render_scale = scale;
    auv_config_reader set;
    auv_config_reader_init(&set, cfg);
    c->water.turbidity = auv_config_read_real_in(&set, "pool.turbidity", 0, 0, 5);
    c->water.light = auv_config_read_real_in(&set, "pool.light", 1, 0.05, 4);
    const double clear_rgb[3] = {55, 125, 150};
    double rgb[3];
    auv_config_read_vec3(&set, "pool.water_colour", clear_rgb, rgb);
    for (int k = 0; k < 3; k++) {
        if (!(rgb[k] >= 0 && rgb[k] <= 255))
            auv_config_reader_fail(&set, "pool.water_colour", "must be [r, g, b] in 0..255, got [%g, %g, %g]", rgb[0],
                                   rgb[1], rgb[2]);
        c->water.colour[2 - k] = rgb[k];
    }
    const char *palette = auv_config_read_string(&set, "pool.tile_palette", "white");
    if (!auv::scene::palette_from_name(palette, &c->water.palette))
        auv_config_reader_fail(&set, "pool.tile_palette", "must be white, pale_blue, cyan, grey or mixed, got \"%s\"",
                               palette);
    if (auv_config_reader_status(&set, err, errlen)) return nullptr;
    sim_cameras *raw = c.get();
    c->worker = std::thread([raw] { raw->run(); });
    return c.release();
}

void sim_cameras_free(sim_cameras *c)
{
    if (!c) return;
    {
        std::lock_guard<std::mutex> lock(c->mutex);
        c->stopping = true;
    }
    c->wake.notify_all();
    if (c->worker.joinable()) c->worker.join();
    delete c;
}

void sim_cameras_command(sim_cameras *c, const char *camera, int mode, double rate)
{
    int i = !std::strcmp(camera, "front") ? FRONT : !std::strcmp(camera, "down") ? DOWN : -1;
    if (i < 0) {
        auv_warn("CAMERA_CMD", "no simulated camera \"%s\" (front, down)", camera);
        return;
    }
    Camera &cam = c->cams[i];
    bool on = mode == AUV_CAMERA_CMD_T_MODE_COLOR || mode == AUV_CAMERA_CMD_T_MODE_GREY;
    double r = rate > 0 && std::isfinite(rate) ? rate : c->default_rate;
    if (on && (!cam.on || std::fabs(1.0 / r - cam.period) > 1e-9))
        auv_info("%s camera on at %g frames a second", kNames[i], r);
    if (!on && cam.on) auv_info("%s camera off", kNames[i]);
    if (on && !cam.on) cam.next = 0; /* the first frame at once */
    cam.on = on;
    cam.period = 1.0 / r;
}

void sim_cameras_update(sim_cameras *c, const sim_world *w, int64_t utime)
{
    for (int i = 0; i < N_CAMERAS; i++) {
        Camera &cam = c->cams[i];
        if (!cam.on || w->time + 1e-9 < cam.next) continue;
        cam.next = cam.next + cam.period < w->time ? w->time + cam.period : cam.next + cam.period;
        /* At a high warp a camera's frames would come faster than a machine draws,
         * compresses, sends, detects and logs them: past max_wall_rate the frame is
         * not taken (the camera gives fewer frames per simulated second), so the
         * rest of the simulation keeps its pace. */
        int64_t wall = auv_clock_mono_us();
        if (cam.last_wall_us && wall - cam.last_wall_us < int64_t(1e6 / c->max_wall_rate)) {
            c->skipped++;
            continue;
        }
        cam.last_wall_us = wall;
        {
            std::lock_guard<std::mutex> lock(c->mutex);
            Job &job = c->jobs[i];
            if (job.pending) c->skipped++; /* the last one was never drawn: this one replaces it */
            std::memcpy(job.position, w->body.position, sizeof job.position);
            job.heading = w->body.heading;
            job.time = w->time;
            job.utime = utime;
            job.sequence = cam.sequence++;
            job.pending = true;
        }
        c->wake.notify_one();
    }
}

double sim_cameras_scale(const sim_cameras *c) { return c->render_scale; }

uint64_t sim_cameras_published(const sim_cameras *c) { return c->published.load(); }
uint64_t sim_cameras_skipped(const sim_cameras *c) { return c->skipped.load(); }

double sim_cameras_render_bench(sim_cameras *c, int frames, int *width, int *height)
{
    std::lock_guard<std::mutex> lock(c->mutex); /* the worker stays idle meanwhile */
    if (!c->draw_floor()) return -1;
    auv_camera cam = c->cams[DOWN].model;
    *width = cam.width;
    *height = cam.height;
    const double cx = c->pool.min_corner[0] + c->pool.size[0] / 2, cy = c->pool.min_corner[1] + c->pool.size[1] / 2;
    int64_t t0 = auv_clock_mono_us();
    double checksum = 0;
    for (int i = 0; i < frames; i++) {
        /* A path 1-2 m deep over the whole pool, turning, so every frame differs. */
        double s = 0.05 * i;
        double pos[3] = {cx + 0.4 * c->pool.size[0] * std::sin(0.11 * s), cy + 0.4 * c->pool.size[1] * std::sin(0.07 * s),
                         -1.5 - 0.5 * std::sin(0.3 * s)};
        cv::Mat img = c->renderer->render(cam, pos, 0.2 * s, look_at(pos, 0.2 * s, s, c->seed + uint32_t(i), c->render_scale, c->water));
        checksum += img.data[(size_t(i) * 7919) % img.total()];
    }
    double wall = double(auv_clock_mono_us() - t0) * 1e-6;
    volatile double sink = checksum; /* keeps the renders from being optimised away */
    (void)sink;
    return wall;
}
