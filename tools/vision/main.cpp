// auv-vision: runs the bin detector over image files, one JSON line each,
// or prints its parameters.
//   auv-vision bins [--baseline] [--trace] [--picture DIR] [--set NAME=VALUE]... IMAGE...
//   auv-vision params [--set NAME=VALUE]...
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "clock/clock.h"
#include "vision/vision.h"

namespace {

const char usage[] =
    "usage: auv-vision bins [--baseline] [--trace] [--picture DIR] [--set NAME=VALUE]... IMAGE...\n"
    "  Prints one JSON object a line per image:\n"
    "  {\"file\": NAME, \"bins\": [{\"center_px\": [x, y], \"corners_px\": [[x, y] x4],\n"
    "   \"angle_deg\": A, \"score\": S}, ...], \"ms\": T, \"cpu_ms\": C}\n"
    "  ms: wall time of the detection, cpu_ms: this thread's CPU time for it\n"
    "  --baseline    the OpenCV baseline detector (Canny, findContours, approxPolyDP)\n"
    "  --trace       (ours) adds \"regions\": [{\"center_px\": [x, y], \"pixels\": N,\n"
    "                \"fate\": F}, ...]: each region of an interior's size and the step\n"
    "                that dropped it (\"bin model\", \"too large\", ...) or \"found\"\n"
    "  --picture DIR (ours; implies --trace) also writes DIR/NAME.png, the image with\n"
    "                the barriers between regions in red (edges and bright ridges: a\n"
    "                gap in a ring is where an interior leaked), each traced region's\n"
    "                centre and fate (green: found, yellow: bin model, orange: other)\n"
    "                and each bin found outlined in green\n"
    "  --set N=V     a detector parameter (docs/vision.md), e.g. --set scale=1\n"
    "usage: auv-vision params [--set NAME=VALUE]...\n"
    "  Prints the detector's parameters, as --set leaves them, as one JSON object\n"
    "  {\"scale\": 0.5, ...}\n";

// --set NAME=VALUE's argument into params; false (with a message) when it is
// not a number for one of the detector's parameters.
bool set_param(auv_bin_params &params, const char *arg)
{
    const char *eq = strchr(arg, '=');
    char *end = nullptr;
    std::string name = eq ? std::string(arg, size_t(eq - arg)) : arg;
    double v = eq ? strtod(eq + 1, &end) : 0;
    if (!eq || end == eq + 1 || *end || auv_bin_params_set(&params, name.c_str(), v) != 0) {
        fprintf(stderr, "auv-vision: --set %s: expected NAME=NUMBER with a parameter of docs/vision.md\n", arg);
        return false;
    }
    return true;
}

// auv-vision params: every parameter by name, in the order of auv_bin_params.
int print_params(int argc, char **argv)
{
    auv_bin_params params;
    auv_bin_params_default(&params);
    for (int i = 2; i < argc; i++) {
        if (strcmp(argv[i], "--set") == 0 && i + 1 < argc) {
            if (!set_param(params, argv[++i])) return 64;
        } else {
            fprintf(stderr, "auv-vision: params: unknown argument %s\n%s", argv[i], usage);
            return 64;
        }
    }
    std::string line = "{";
    for (size_t i = 0; const char *name = auv_bin_params_name(i); i++) {
        double v = 0;
        auv_bin_params_get(&params, name, &v);
        char buf[128];
        snprintf(buf, sizeof buf, "%s\"%s\": %.17g", i ? ", " : "", name, v);
        line += buf;
    }
    puts((line + "}").c_str());
    return 0;
}

std::string json_string(const char *s)
{
    std::string out = "\"";
    for (const char *c = s; *c; c++) {
        unsigned char u = static_cast<unsigned char>(*c);
        if (u == '"' || u == '\\') {
            out += '\\';
            out += char(u);
        } else if (u < 0x20) {
            char buf[8];
            snprintf(buf, sizeof buf, "\\u%04x", u);
            out += buf;
        } else {
            out += char(u);
        }
    }
    return out + "\"";
}

// CPU time of this thread: what the detection cost, whatever else shares the core.
double thread_cpu_ms()
{
    timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return double(t.tv_sec) * 1e3 + double(t.tv_nsec) / 1e6;
}

void print_result(const char *file, const std::vector<auv_bin> &bins, double ms, double cpu_ms,
                  const std::vector<auv::vision::RegionTrace> *trace)
{
    std::string line = "{\"file\": " + json_string(file) + ", \"bins\": [";
    char buf[512];
    for (size_t i = 0; i < bins.size(); i++) {
        const auv_bin &b = bins[i];
        snprintf(buf, sizeof buf,
                 "%s{\"center_px\": [%.2f, %.2f], \"corners_px\": [[%.2f, %.2f], [%.2f, %.2f], "
                 "[%.2f, %.2f], [%.2f, %.2f]], \"angle_deg\": %.2f, \"score\": %.3f}",
                 i ? ", " : "", b.center_px[0], b.center_px[1], b.corners_px[0][0],
                 b.corners_px[0][1], b.corners_px[1][0], b.corners_px[1][1], b.corners_px[2][0],
                 b.corners_px[2][1], b.corners_px[3][0], b.corners_px[3][1],
                 b.angle * 180.0 / M_PI, b.score);
        line += buf;
    }
    snprintf(buf, sizeof buf, "], \"ms\": %.3f, \"cpu_ms\": %.3f", ms, cpu_ms);
    line += buf;
    if (trace) {
        line += ", \"regions\": [";
        for (size_t i = 0; i < trace->size(); i++) {
            const auv::vision::RegionTrace &r = (*trace)[i];
            snprintf(buf, sizeof buf, "%s{\"center_px\": [%.1f, %.1f], \"pixels\": %.0f, \"fate\": \"%s\"}",
                     i ? ", " : "", r.center_px[0], r.center_px[1], r.pixels, auv::vision::region_fate_name(r.fate));
            line += buf;
        }
        line += "]";
    }
    line += "}";
    puts(line.c_str());
}

// --picture: the image, the working pass's barriers over it in red (scaled back
// to the image's size), each traced region's centre with its fate, each bin
// found outlined. What a look at a missed bin starts from (docs/vision.md).
cv::Mat picture(const cv::Mat &image, const cv::Mat &barriers, const std::vector<auv_bin> &bins,
                const std::vector<auv::vision::RegionTrace> &trace)
{
    cv::Mat out = image.clone();
    if (!barriers.empty()) {
        cv::Mat big;
        cv::resize(barriers, big, image.size(), 0, 0, cv::INTER_NEAREST);
        out.setTo(cv::Scalar(0, 0, 255), big);  // BGR
    }
    const cv::Scalar green(0, 255, 0), yellow(0, 255, 255), orange(0, 140, 255);
    for (const auv_bin &b : bins) {
        std::vector<cv::Point> poly;
        for (const auto &c : b.corners_px) poly.emplace_back(int(std::lround(c[0])), int(std::lround(c[1])));
        cv::polylines(out, poly, true, green, 2, cv::LINE_8);
    }
    for (const auv::vision::RegionTrace &r : trace) {
        const cv::Scalar colour = r.fate == auv::vision::RegionFate::FOUND       ? green
                                  : r.fate == auv::vision::RegionFate::BIN_MODEL ? yellow
                                                                                 : orange;
        const cv::Point at(int(std::lround(r.center_px[0])), int(std::lround(r.center_px[1])));
        cv::circle(out, at, 4, colour, cv::FILLED);
        cv::putText(out, auv::vision::region_fate_name(r.fate), at + cv::Point(6, 4), cv::FONT_HERSHEY_SIMPLEX,
                    0.4, colour, 1, cv::LINE_AA);
    }
    return out;
}

// DIR/NAME.png for the image file (its name without folder or extension).
std::string picture_path(const char *dir, const char *file)
{
    return (std::filesystem::path(dir) / std::filesystem::path(file).stem()).string() + ".png";
}

}  // namespace

int main(int argc, char **argv)
{
    bool help = argc >= 2 && strcmp(argv[1], "--help") == 0;
    if (argc >= 2 && strcmp(argv[1], "params") == 0) return print_params(argc, argv);
    if (argc < 2 || strcmp(argv[1], "bins") != 0) {
        fputs(usage, help ? stdout : stderr);
        return help ? 0 : 64;
    }
    auv_bin_params params;
    auv_bin_params_default(&params);
    bool baseline = false, traced = false;
    const char *picture_dir = nullptr;
    std::vector<const char *> files;
    for (int i = 2; i < argc; i++) {
        if (strcmp(argv[i], "--baseline") == 0) {
            baseline = true;
        } else if (strcmp(argv[i], "--trace") == 0) {
            traced = true;
        } else if (strcmp(argv[i], "--picture") == 0 && i + 1 < argc) {
            picture_dir = argv[++i];
            traced = true;
        } else if (strcmp(argv[i], "--set") == 0 && i + 1 < argc) {
            if (!set_param(params, argv[++i])) return 64;
        } else if (strcmp(argv[i], "--") == 0) {
            for (i++; i < argc; i++) files.push_back(argv[i]);
        } else if (argv[i][0] == '-' && argv[i][1]) {
            fprintf(stderr, "auv-vision: unknown option %s\n%s", argv[i], usage);
            return 64;
        } else {
            files.push_back(argv[i]);
        }
    }
    if (baseline && traced) {
        fprintf(stderr, "auv-vision: --trace and --picture are for our detector, not --baseline\n%s", usage);
        return 64;
    }
    // One core, as the camera process runs it.
    cv::setNumThreads(1);
    int failed = 0;
    for (const char *file : files) {
        cv::Mat image;
        try {
            image = cv::imread(file, cv::IMREAD_COLOR);
        } catch (const cv::Exception &) {
            image.release();
        }
        if (image.empty()) {
            fprintf(stderr, "auv-vision: %s: cannot read or decode the image\n", file);
            printf("{\"file\": %s, \"bins\": [], \"error\": \"cannot read or decode the image\"}\n",
                   json_string(file).c_str());
            failed++;
            continue;
        }
        int64_t t0 = auv_clock_mono_us();
        double cpu0 = thread_cpu_ms();
        std::vector<auv_bin> bins;
        std::vector<auv::vision::RegionTrace> trace;
        cv::Mat barriers;
        try {
            bins = baseline ? auv::vision::find_bins_baseline(image, params)
                            : auv::vision::find_bins(image, params, traced ? &trace : nullptr,
                                                     picture_dir ? &barriers : nullptr);
        } catch (const cv::Exception &e) {
            fprintf(stderr, "auv-vision: %s: detection failed: %s\n", file, e.err.c_str());
            printf("{\"file\": %s, \"bins\": [], \"error\": \"detection failed\"}\n",
                   json_string(file).c_str());
            failed++;
            continue;
        }
        double ms = double(auv_clock_mono_us() - t0) / 1000.0;
        print_result(file, bins, ms, thread_cpu_ms() - cpu0, traced ? &trace : nullptr);
        if (picture_dir) {
            const std::string out = picture_path(picture_dir, file);
            bool written = false;
            try {
                written = cv::imwrite(out, picture(image, barriers, bins, trace));
            } catch (const cv::Exception &) {
                written = false;
            }
            if (!written) {
                fprintf(stderr, "auv-vision: %s: cannot write its picture %s\n", file, out.c_str());
                failed++;
            }
        }
    }
    fflush(stdout);
    return failed ? 1 : 0;
}
