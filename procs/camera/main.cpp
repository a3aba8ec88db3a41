// auv-camera: one camera (--name front or --name down). Sleeps until a
// CAMERA_CMD starts it, then publishes FRAME_<NAME> events with the frames
// JPEG-compressed and the bins found in them (docs/config/camera.md).
#include <opencv2/core.hpp>

#include "camera_loop.h"

int main(int argc, char **argv)
{
    auv_proc_spec spec = {};
    spec.name = "camera";
    spec.summary = "a camera (V4L2, video file, folder of images or the simulator's frames) "
                   "publishing FRAME_<NAME> events with bin detections; --name front or down";
    spec.needs_config = true;
    int status;
    auv_proc *p = auv_proc_start(argc, argv, &spec, &status);
    if (!p) return status;
    // Vision on one core: the camera must not take the machine from control. A replay
    // (nothing else runs) may use them all: the detector's results do not depend on it.
    cv::setNumThreads(auv_proc_replaying(p) ? -1 : 1);
    static Camera cam;
    if (camera_init(&cam, p) != 0) {
        auv_proc_free(p);
        return 78;
    }
    status = auv_proc_run(p);
    camera_fini(&cam);
    auv_proc_free(p);
    return status;
}
