/* An emulated UVC camera at the ioctl boundary, for testing the camera process's V4L2
 * path with no camera: preloaded (LD_PRELOAD) into a process, it answers open(),
 * ioctl(), mmap() and poll() on one device path as a UVC webcam's driver would.
 *
 *   AUV_UVC_EMU_DEVICE  the path it plays (e.g. /dev/video-emu0); every other path is the
 *                       real one
 *   AUV_UVC_EMU_FRAMES  a folder of JPEG files: the MJPEG frames, in name order, looping;
 *                       a YUYV frame is uniform grey, its luma 20 + 8 * (sequence % 25), so
 *                       a test can tell which capture it was given
 *   AUV_UVC_EMU_LOG     a file where every setting that reached the "driver" is written, one
 *                       line each (S_FMT, S_PARM, S_CTRL), for the test to read
 *
 * What it advertises is a common 1080p UVC webcam's: MJPG and YUYV at 640x480 and
 * 320x240, 30 frames a second (5..30), and controls with those cameras' ranges:
 * brightness 0..255, contrast 0..255, saturation 0..255, gain 0..255, exposure_auto (menu:
 * 1 manual, 3 aperture priority), exposure_absolute 3..2047, white_balance_temperature_auto,
 * white_balance_temperature 2000..6500 (step 10, as some drivers round). No hue.
 *
 * The device's descriptor is a timerfd that fires at the frame rate once streaming is on,
 * so poll() on it behaves as on a camera. Each expiry is one frame captured into the next
 * queued buffer; a frame with no queued buffer is dropped, as a driver drops it, though
 * its sequence number is counted. Test code, not part of the vehicle: it is built into
 * build/lib/auv-uvc-emu.so. */
#include <dirent.h>
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#define EMU_BUFFERS_MAX 8
#define EMU_FRAMES_MAX 64
#define EMU_BUF_BYTES (640 * 480 * 2)

typedef struct {
    uint32_t id, type;
    int32_t min, max, step, def, value;
    const char *name;
} emu_control;

static emu_control controls[] = {
    {V4L2_CID_BRIGHTNESS, V4L2_CTRL_TYPE_INTEGER, 0, 255, 1, 128, 128, "Brightness"},
    {V4L2_CID_CONTRAST, V4L2_CTRL_TYPE_INTEGER, 0, 255, 1, 128, 128, "Contrast"},
    {V4L2_CID_SATURATION, V4L2_CTRL_TYPE_INTEGER, 0, 255, 1, 128, 128, "Saturation"},
    {V4L2_CID_GAIN, V4L2_CTRL_TYPE_INTEGER, 0, 255, 1, 0, 0, "Gain"},
    {V4L2_CID_EXPOSURE_AUTO, V4L2_CTRL_TYPE_MENU, 0, 3, 1, 3, 3, "Exposure, Auto"},
    {V4L2_CID_EXPOSURE_ABSOLUTE, V4L2_CTRL_TYPE_INTEGER, 3, 2047, 1, 250, 250, "Exposure (Absolute)"},
    {V4L2_CID_AUTO_WHITE_BALANCE, V4L2_CTRL_TYPE_BOOLEAN, 0, 1, 1, 1, 1, "White Balance Temperature, Auto"},
    {V4L2_CID_WHITE_BALANCE_TEMPERATURE, V4L2_CTRL_TYPE_INTEGER, 2000, 6500, 10, 4000, 4000,
     "White Balance Temperature"},
};
#define N_CONTROLS (sizeof controls / sizeof controls[0])

static const uint32_t formats[] = {V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUYV};
static const uint32_t sizes[][2] = {{640, 480}, {320, 240}};

static struct {
    int fd; /* the timerfd that stands for the device; -1 closed */
    uint32_t pixfmt, width, height, fps;
    bool streaming;
    uint32_t n_buffers;
    uint8_t *mem[EMU_BUFFERS_MAX];
    bool queued[EMU_BUFFERS_MAX], filled[EMU_BUFFERS_MAX];
    uint32_t used[EMU_BUFFERS_MAX], seq_of[EMU_BUFFERS_MAX];
    uint32_t fill_order[EMU_BUFFERS_MAX], n_fill; /* filled buffers, oldest first */
    uint32_t sequence;                             /* frames captured, dropped ones too */
    char *jpeg[EMU_FRAMES_MAX];
    size_t jpeg_len[EMU_FRAMES_MAX];
    int n_jpeg;
} cam = {.fd = -1, .pixfmt = V4L2_PIX_FMT_YUYV, .width = 640, .height = 480, .fps = 30};

static int (*real_open)(const char *, int, ...);
static int (*real_openat)(int, const char *, int, ...);
static int (*real_close)(int);
static int (*real_ioctl)(int, unsigned long, ...);
static void *(*real_mmap)(void *, size_t, int, int, int, off_t);
static int (*real_munmap)(void *, size_t);

static void resolve(void)
{
    if (real_open) return;
    real_open = (int (*)(const char *, int, ...))dlsym(RTLD_NEXT, "open");
    real_openat = (int (*)(int, const char *, int, ...))dlsym(RTLD_NEXT, "openat");
    real_close = (int (*)(int))dlsym(RTLD_NEXT, "close");
    real_ioctl = (int (*)(int, unsigned long, ...))dlsym(RTLD_NEXT, "ioctl");
    real_mmap = (void *(*)(void *, size_t, int, int, int, off_t))dlsym(RTLD_NEXT, "mmap");
    real_munmap = (int (*)(void *, size_t))dlsym(RTLD_NEXT, "munmap");
}

static void note(const char *fmt, ...)
{
    const char *path = getenv("AUV_UVC_EMU_LOG");
    if (!path) return;
    FILE *f = fopen(path, "a");
    if (!f) return;
    va_list ap;
    va_start(ap, fmt);
    vfprintf(f, fmt, ap);
    va_end(ap);
    fputc('\n', f);
    fclose(f);
}

static int by_name(const struct dirent **a, const struct dirent **b) { return strcmp((*a)->d_name, (*b)->d_name); }

static void load_jpegs(void)
{
    const char *dir = getenv("AUV_UVC_EMU_FRAMES");
    if (!dir || cam.n_jpeg) return;
    struct dirent **names;
    int n = scandir(dir, &names, NULL, by_name);
    for (int i = 0; i < n; i++) {
        size_t l = strlen(names[i]->d_name);
        if (cam.n_jpeg < EMU_FRAMES_MAX && l > 4 && strcmp(names[i]->d_name + l - 4, ".jpg") == 0) {
            char path[4096];
            snprintf(path, sizeof path, "%s/%s", dir, names[i]->d_name);
            FILE *f = fopen(path, "rb");
            if (f) {
                char *buf = malloc(EMU_BUF_BYTES);
                size_t got = buf ? fread(buf, 1, EMU_BUF_BYTES, f) : 0;
                fclose(f);
                if (got > 0 && got < EMU_BUF_BYTES) {
                    cam.jpeg[cam.n_jpeg] = buf;
                    cam.jpeg_len[cam.n_jpeg++] = got;
                } else {
                    free(buf);
                }
            }
        }
        free(names[i]);
    }
    if (n >= 0) free(names);
}

static bool is_device(const char *path)
{
    const char *dev = getenv("AUV_UVC_EMU_DEVICE");
    return dev && path && strcmp(path, dev) == 0;
}

static int open_device(void)
{
    if (cam.fd >= 0) {
        errno = EBUSY;
        return -1;
    }
    load_jpegs();
    cam.fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    note("open");
    return cam.fd;
}

int open(const char *path, int flags, ...)
{
    resolve();
    if (is_device(path)) return open_device();
    va_list ap;
    va_start(ap, flags);
    int mode = va_arg(ap, int);
    va_end(ap);
    return real_open(path, flags, mode);
}

int open64(const char *path, int flags, ...) __attribute__((alias("open")));

int openat(int dirfd, const char *path, int flags, ...)
{
    resolve();
    if (is_device(path)) return open_device();
    va_list ap;
    va_start(ap, flags);
    int mode = va_arg(ap, int);
    va_end(ap);
    return real_openat(dirfd, path, flags, mode);
}

static void stop_streaming(void)
{
    struct itimerspec off = {0};
    timerfd_settime(cam.fd, 0, &off, NULL);
    cam.streaming = false;
    cam.n_fill = 0;
    memset(cam.queued, 0, sizeof cam.queued);
    memset(cam.filled, 0, sizeof cam.filled);
}

int close(int fd)
{
    resolve();
    if (fd >= 0 && fd == cam.fd) {
        stop_streaming();
        cam.fd = -1;
        note("close");
    }
    return real_close(fd);
}

static emu_control *control(uint32_t id)
{
    for (size_t i = 0; i < N_CONTROLS; i++)
        if (controls[i].id == id) return &controls[i];
    return NULL;
}

/* One frame into buffer b: a JPEG from the folder, or the pattern. */
static void capture_into(uint32_t b, uint32_t seq)
{
    if (cam.pixfmt == V4L2_PIX_FMT_MJPEG && cam.n_jpeg > 0) {
        int k = (int)(seq % (uint32_t)cam.n_jpeg);
        memcpy(cam.mem[b], cam.jpeg[k], cam.jpeg_len[k]);
        cam.used[b] = (uint32_t)cam.jpeg_len[k];
    } else {
        uint32_t n = cam.width * cam.height * 2;
        uint8_t luma = (uint8_t)(20 + 8 * (seq % 25));
        for (uint32_t i = 0; i < n; i += 2) {
            cam.mem[b][i] = luma;
            cam.mem[b][i + 1] = 128;
        }
        cam.used[b] = n;
    }
    cam.seq_of[b] = seq;
}

/* The frames the timer says were captured since the last look. */
static void capture_due(void)
{
    uint64_t expiries = 0;
    if (!cam.streaming || read(cam.fd, &expiries, sizeof expiries) != sizeof expiries) return;
    for (uint64_t e = 0; e < expiries; e++) {
        uint32_t seq = cam.sequence++;
        for (uint32_t b = 0; b < cam.n_buffers; b++) {
            if (cam.queued[b] && !cam.filled[b]) {
                capture_into(b, seq);
                cam.queued[b] = false;
                cam.filled[b] = true;
                cam.fill_order[cam.n_fill++] = b;
                break;
            }
        }
    }
}

static int emu_ioctl(unsigned long req, void *arg)
{
    switch (req) {
    case VIDIOC_QUERYCAP: {
        struct v4l2_capability *c = arg;
        memset(c, 0, sizeof *c);
        snprintf((char *)c->driver, sizeof c->driver, "uvcvideo");
        snprintf((char *)c->card, sizeof c->card, "Emulated UVC Camera");
        snprintf((char *)c->bus_info, sizeof c->bus_info, "usb-emu-1");
        c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
        c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
        return 0;
    }
    case VIDIOC_ENUM_FMT: {
        struct v4l2_fmtdesc *d = arg;
        if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || d->index >= 2) return errno = EINVAL, -1;
        d->pixelformat = formats[d->index];
        d->flags = d->index == 0 ? V4L2_FMT_FLAG_COMPRESSED : 0;
        snprintf((char *)d->description, sizeof d->description, d->index == 0 ? "Motion-JPEG" : "YUYV 4:2:2");
        return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
        struct v4l2_frmsizeenum *f = arg;
        if (f->index >= 2) return errno = EINVAL, -1;
        f->type = V4L2_FRMSIZE_TYPE_DISCRETE;
        f->discrete.width = sizes[f->index][0];
        f->discrete.height = sizes[f->index][1];
        return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT: {
        struct v4l2_format *f = arg;
        if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return errno = EINVAL, -1;
        if (req != VIDIOC_G_FMT) {
            if (cam.streaming) return errno = EBUSY, -1;
            uint32_t want = f->fmt.pix.pixelformat;
            uint32_t fmt = (want == V4L2_PIX_FMT_MJPEG || want == V4L2_PIX_FMT_YUYV) ? want : V4L2_PIX_FMT_YUYV;
            /* the nearest offered size, as a driver does */
            int best = f->fmt.pix.width <= 480 ? 1 : 0;
            note("S_FMT asked %ux%u %.4s granted %ux%u %.4s", f->fmt.pix.width, f->fmt.pix.height,
                 (char *)&want, sizes[best][0], sizes[best][1], (char *)&fmt);
            if (req == VIDIOC_S_FMT) {
                cam.pixfmt = fmt;
                cam.width = sizes[best][0];
                cam.height = sizes[best][1];
            }
        }
        memset(&f->fmt.pix, 0, sizeof f->fmt.pix);
        f->fmt.pix.width = cam.width;
        f->fmt.pix.height = cam.height;
        f->fmt.pix.pixelformat = cam.pixfmt;
        f->fmt.pix.field = V4L2_FIELD_NONE;
        f->fmt.pix.bytesperline = cam.pixfmt == V4L2_PIX_FMT_YUYV ? cam.width * 2 : 0;
        f->fmt.pix.sizeimage = cam.width * cam.height * 2;
        return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
        struct v4l2_streamparm *p = arg;
        if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return errno = EINVAL, -1;
        if (req == VIDIOC_S_PARM) {
            struct v4l2_fract t = p->parm.capture.timeperframe;
            double want = t.numerator ? (double)t.denominator / t.numerator : 30;
            uint32_t fps = want >= 22.5 ? 30 : want >= 12.5 ? 15 : want >= 7.5 ? 10 : 5;
            note("S_PARM asked %g granted %u", want, fps);
            cam.fps = fps;
        }
        memset(&p->parm, 0, sizeof p->parm);
        p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
        p->parm.capture.timeperframe.numerator = 1;
        p->parm.capture.timeperframe.denominator = cam.fps;
        return 0;
    }
    case VIDIOC_QUERYCTRL: {
        struct v4l2_queryctrl *q = arg;
        emu_control *c = control(q->id);
        if (!c) return errno = EINVAL, -1;
        memset(q, 0, sizeof *q);
        q->id = c->id;
        q->type = c->type;
        snprintf((char *)q->name, sizeof q->name, "%s", c->name);
        q->minimum = c->min;
        q->maximum = c->max;
        q->step = c->step;
        q->default_value = c->def;
        return 0;
    }
    case VIDIOC_QUERYMENU: {
        struct v4l2_querymenu *m = arg;
        /* exposure_auto offers manual (1) and aperture priority (3), as UVC webcams do */
        if (m->id != V4L2_CID_EXPOSURE_AUTO || (m->index != 1 && m->index != 3)) return errno = EINVAL, -1;
        snprintf((char *)m->name, sizeof m->name, m->index == 1 ? "Manual Mode" : "Aperture Priority Mode");
        return 0;
    }
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
        struct v4l2_control *v = arg;
        emu_control *c = control(v->id);
        if (!c) return errno = EINVAL, -1;
        if (req == VIDIOC_S_CTRL) {
            if (v->value < c->min || v->value > c->max) return errno = ERANGE, -1;
            if (c->type == V4L2_CTRL_TYPE_MENU && v->value != 1 && v->value != 3) return errno = EINVAL, -1;
            /* manual exposure and temperature only take when their automatic mode is off */
            const emu_control *exposure_auto = control(V4L2_CID_EXPOSURE_AUTO);
            const emu_control *wb_auto = control(V4L2_CID_AUTO_WHITE_BALANCE);
            if ((c->id == V4L2_CID_EXPOSURE_ABSOLUTE && exposure_auto && exposure_auto->value != 1) ||
                (c->id == V4L2_CID_WHITE_BALANCE_TEMPERATURE && wb_auto && wb_auto->value))
                return errno = EACCES, -1;
            c->value = c->min + (v->value - c->min) / c->step * c->step; /* the driver rounds down to its step */
            note("S_CTRL %s %d granted %d", c->name, v->value, c->value);
        }
        v->value = c->value;
        return 0;
    }
    case VIDIOC_REQBUFS: {
        struct v4l2_requestbuffers *r = arg;
        if (r->memory != V4L2_MEMORY_MMAP || cam.streaming) return errno = EINVAL, -1;
        for (uint32_t b = 0; b < cam.n_buffers; b++) free(cam.mem[b]);
        cam.n_buffers = r->count > EMU_BUFFERS_MAX ? EMU_BUFFERS_MAX : r->count;
        for (uint32_t b = 0; b < cam.n_buffers; b++) cam.mem[b] = calloc(1, EMU_BUF_BYTES);
        r->count = cam.n_buffers;
        return 0;
    }
    case VIDIOC_QUERYBUF: {
        struct v4l2_buffer *b = arg;
        if (b->index >= cam.n_buffers) return errno = EINVAL, -1;
        b->length = EMU_BUF_BYTES;
        b->m.offset = b->index * 0x100000u;
        return 0;
    }
    case VIDIOC_QBUF: {
        struct v4l2_buffer *b = arg;
        if (b->index >= cam.n_buffers || cam.queued[b->index] || cam.filled[b->index]) return errno = EINVAL, -1;
        cam.queued[b->index] = true;
        return 0;
    }
    case VIDIOC_DQBUF: {
        struct v4l2_buffer *b = arg;
        capture_due();
        if (cam.n_fill == 0) return errno = EAGAIN, -1;
        uint32_t k = cam.fill_order[0];
        memmove(cam.fill_order, cam.fill_order + 1, --cam.n_fill * sizeof cam.fill_order[0]);
        cam.filled[k] = false;
        b->index = k;
        b->bytesused = cam.used[k];
        b->sequence = cam.seq_of[k];
        b->field = V4L2_FIELD_NONE;
        b->flags = V4L2_BUF_FLAG_MAPPED | V4L2_BUF_FLAG_DONE;
        return 0;
    }
    case VIDIOC_STREAMON: {
        struct itimerspec on = {.it_interval = {0, 1000000000L / cam.fps}, .it_value = {0, 1000000000L / cam.fps}};
        timerfd_settime(cam.fd, 0, &on, NULL);
        cam.streaming = true;
        note("STREAMON %ux%u %.4s %u fps", cam.width, cam.height, (char *)&cam.pixfmt, cam.fps);
        return 0;
    }
    case VIDIOC_STREAMOFF:
        stop_streaming();
        note("STREAMOFF");
        return 0;
    default:
        return errno = ENOTTY, -1;
    }
}

int ioctl(int fd, unsigned long req, ...)
{
    resolve();
    va_list ap;
    va_start(ap, req);
    void *arg = va_arg(ap, void *);
    va_end(ap);
    if (fd >= 0 && fd == cam.fd) return emu_ioctl(req, arg);
    return real_ioctl(fd, req, arg);
}

void *mmap(void *addr, size_t len, int prot, int flags, int fd, off_t off)
{
    resolve();
    if (fd >= 0 && fd == cam.fd) {
        uint32_t b = (uint32_t)(off / 0x100000);
        if (b >= cam.n_buffers || len > EMU_BUF_BYTES) return errno = EINVAL, MAP_FAILED;
        return cam.mem[b];
    }
    return real_mmap(addr, len, prot, flags, fd, off);
}

void *mmap64(void *addr, size_t len, int prot, int flags, int fd, off_t off) __attribute__((alias("mmap")));

int munmap(void *addr, size_t len)
{
    resolve();
    for (uint32_t b = 0; b < cam.n_buffers; b++)
        if (addr == cam.mem[b]) return 0;
    return real_munmap(addr, len);
}
