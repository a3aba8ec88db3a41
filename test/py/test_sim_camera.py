"""The simulator's camera frames (docs/protocols/sim-camera.md): only while a camera is
on, at the commanded rate, JPEG of what the down camera sees from the true pose, which
the project's bin detector (auv-vision bins) recognises."""
import json
import subprocess
import threading
import time

import pytest

import cv2
import numpy as np

from simrun import Sim


class Frames:
    def __init__(self, url, channel):
        import lcm
        from auv import frame_event_t
        import auvtools
        self.type, self.msgs, self.stop_flag = frame_event_t, [], False
        self.lc, self.frames_lc = lcm.LCM(url), lcm.LCM(auvtools.frames_url(url))  # the simulator's frames' group
        self.frames_lc.subscribe(channel, lambda c, d: self.msgs.append(frame_event_t.decode(d)))
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop_flag:
            self.frames_lc.handle_timeout(50)

    def command(self, mode, rate):
        from auv import camera_cmd_t
        m = camera_cmd_t()
        m.utime, m.camera, m.mode, m.rate = int(time.time() * 1e6), 'down', mode, rate
        self.lc.publish('CAMERA_CMD', m.encode())

    def close(self):
        self.stop_flag = True
        self.thread.join(1)


def test_down_camera_frames_only_while_on_and_showing_the_bin_below(bin_path, run_dir, proc_env, lcm_url, tmp_path):
    from auv import camera_cmd_t
    # Over the first bin of config/sim.conf ([3, 2], yaw 0.4), 2.5 m deep: 2 m above the floor.
    sets = ['sim.start_position=[3,2,-2.5]', 'sim.start_heading=0.4', 'pool.bins={[3, 2, 0.4]}']
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets) as sim:
        frames = Frames(lcm_url, 'SIM_FRAME_DOWN')
        time.sleep(0.6)
        assert frames.msgs == [], 'frames before any camera command'
        frames.command(camera_cmd_t.MODE_COLOR, 5)
        time.sleep(2.2)
        frames.command(camera_cmd_t.MODE_OFF, 0)
        time.sleep(0.5)
        n_on = len(frames.msgs)
        time.sleep(0.8)
        n_after = len(frames.msgs)
        frames.close()
    # Five a second by the frames' own times (how many fit in the test's 2.2 s of wall time
    # depends on the machine's load, not on the simulator).
    assert n_on >= 4, '%d frames in 2.2 s at 5 a second' % n_on
    spacing = [(b.utime - a.utime) / 1e6 for a, b in zip(frames.msgs, frames.msgs[1:n_on])]
    # Five a second of the simulator's clock, never faster; a frame the renderer (nice 5, on a
    # thread of its own) could not draw in time is skipped, so a loaded machine shows longer gaps.
    assert min(spacing) > 0.19, spacing
    assert sorted(spacing)[len(spacing) // 2] == pytest.approx(0.2, rel=0.05), spacing
    assert n_after == n_on, 'frames kept coming after MODE_OFF'
    seqs = [m.sequence for m in frames.msgs]
    # Counted from the first; a gap is a frame the renderer skipped, so the receiver can tell.
    assert seqs[0] == 0 and all(b > a for a, b in zip(seqs, seqs[1:])), seqs
    m = frames.msgs[-1]
    assert (m.camera, m.encoding, m.channels, m.n_detections) == ('down', 'jpeg', 3, 0)
    assert 0 < m.size <= 60000
    img = cv2.imdecode(np.frombuffer(bytes(m.data), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (m.height, m.width, 3) == (480, 640, 3)
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    # The bin's black interior fills the centre; the light tiles the corners.
    assert grey[220:260, 300:340].mean() < 70
    assert min(grey[:40, :40].mean(), grey[-40:, -40:].mean()) > 110
    path = tmp_path / 'down.jpg'
    path.write_bytes(bytes(m.data))
    res = subprocess.run([bin_path('vision'), 'bins', str(path)], capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    found = json.loads(res.stdout.splitlines()[0])['bins']
    assert found, 'the detector found no bin under the vehicle'
    cx, cy = found[0]['center_px']
    assert abs(cx - 319.5) < 40 and abs(cy - 239.5) < 40
