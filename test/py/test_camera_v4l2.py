"""auv-camera's V4L2 path, at the ioctl boundary: the process opens what it takes for a UVC
webcam (the emulated camera of test/emu/uvc_camera.c, preloaded), with the controls' real
ranges, formats and frame rates. Checked from both sides: what reached the "driver"
(the emulator's own log of S_FMT, S_PARM, S_CTRL) and what the process published."""
import os
import subprocess
import time

import cv2
import numpy as np
import pytest

from auv import camera_cmd_t, frame_event_t, heartbeat_t, log_entry_t
from bus import Bus
from conftest import BUILD

DEVICE = '/dev/video-auv-emu0'


@pytest.fixture
def jpegs(tmp_path):
    """Three distinct 640x480 JPEG frames (as an MJPEG camera sends them), and their bytes."""
    d = tmp_path / 'mjpeg'
    d.mkdir()
    out = []
    for k in range(3):
        img = np.full((480, 640, 3), 60 + 60 * k, np.uint8)
        cv2.putText(img, 'frame %d' % k, (100, 240), cv2.FONT_HERSHEY_SIMPLEX, 3, (255, 255, 255), 5)
        ok, enc = cv2.imencode('.jpg', img, [cv2.IMWRITE_JPEG_QUALITY, 70])
        assert ok
        (d / ('%02d.jpg' % k)).write_bytes(enc.tobytes())
        out.append(enc.tobytes())
    return d, out


def start(bin_path, run_dir, proc_env, lcm_url, body, frames_dir):
    emu = BUILD / 'lib' / 'auv-uvc-emu.so'
    assert emu.exists(), '%s is not built (make)' % emu
    cfg = run_dir / 'camera.conf'
    cfg.write_text('downcam {\ndevice = "%s";\n%s}\n' % (DEVICE, body))
    env = dict(proc_env)
    env.update(LD_PRELOAD=str(emu), AUV_UVC_EMU_DEVICE=DEVICE, AUV_UVC_EMU_FRAMES=str(frames_dir),
               AUV_UVC_EMU_LOG=str(run_dir / 'uvc-emu.log'))
    return subprocess.Popen([bin_path('camera'), '--name', 'down', '--config', str(cfg), '--lcm-url', lcm_url],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def command(bus, mode, rate):
    m = camera_cmd_t()
    m.utime = int(time.time() * 1e6)
    m.camera = 'down'
    m.mode = mode
    m.rate = rate
    m.save = False
    bus.publish('CAMERA_CMD', m)


def stop(p):
    p.terminate()
    try:
        return p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()
        return p.wait()


def test_mjpeg_camera_settings_mapped_granted_and_frames_passed_on(bin_path, run_dir, proc_env, lcm_url, jpegs):
    frames_dir, sent = jpegs
    bus = Bus(lcm_url, {'FRAME_DOWN': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start(bin_path, run_dir, proc_env, lcm_url,
              'width = 640;\nheight = 480;\nfps = 30;\nbrightness = 0.5;\ncontrast = 0.25;\nsaturation = 1;\n'
              'hue = 0.5;\nexposure = 0.1;\nwhite_balance = 0.5;\nvision = "none";\n', frames_dir)
    try:
        assert bus.wait('HEARTBEAT', lambda h: h.name == 'down', timeout=5)
        command(bus, camera_cmd_t.MODE_COLOR, 5)
        got = bus.wait('FRAME_DOWN', timeout=5)
        assert got, p.stderr.read() if p.poll() is not None else 'no frame'
        assert bus.wait('FRAME_DOWN', start=4, timeout=5)
        # The camera's own JPEG went on byte for byte: not decoded and encoded again.
        evs = bus.all('FRAME_DOWN')
        assert all(bytes(e.data) in sent for e in evs), [len(e.data) for e in evs]
        assert all(e.width == 640 and e.height == 480 and e.channels == 3 for e in evs)

        emu = (run_dir / 'uvc-emu.log').read_text().splitlines()
        # What the driver was asked, in its own units: 0..1 of each control's range.
        assert 'S_FMT asked 640x480 MJPG granted 640x480 MJPG' in emu, emu
        assert 'S_PARM asked 30 granted 30' in emu, emu
        assert 'S_CTRL Brightness 128 granted 128' in emu          # 0 + 0.5 * 255
        assert 'S_CTRL Contrast 64 granted 64' in emu              # 0.25 * 255 = 63.75
        assert 'S_CTRL Saturation 255 granted 255' in emu
        assert 'S_CTRL Exposure, Auto 1 granted 1' in emu          # manual, for the value below
        assert 'S_CTRL Exposure (Absolute) 207 granted 207' in emu  # 3 + 0.1 * 2044
        assert 'S_CTRL White Balance Temperature, Auto 0 granted 0' in emu
        assert 'S_CTRL White Balance Temperature 4250 granted 4250' in emu  # 2000 + 0.5 * 4500, step 10
        # Manual settings reached the driver only after their automatic modes were off.
        assert emu.index('S_CTRL Exposure, Auto 1 granted 1') < emu.index('S_CTRL Exposure (Absolute) 207 granted 207')

        # The missing control is named on the error channel.
        errs = [e for e in bus.all('ERROR') if e.where == DEVICE]
        assert any('no hue control' in e.message for e in errs), [e.message for e in errs]
        assert p.poll() is None
    finally:
        assert stop(p) == 0
        bus.close()
    # The process's own log says what it asked and what the driver granted.
    said = (run_dir / 'down.log').read_text()
    assert 'brightness 0.5 of 0..255 -> 128, granted 128' in said, said[-3000:]
    assert 'format 640x480 MJPG granted' in said and '30 frames a second granted' in said


def test_latest_frame_never_a_backlog(bin_path, run_dir, proc_env, lcm_url, tmp_path):
    """YUYV at 30 frames a second read twice a second: each frame published is the newest
    the camera had, so consecutive ones are about 15 captures apart. A reader that took the
    driver's queue in order would be at most its 4 buffers apart, each frame older. The
    emulator paints capture k in luma 20 + 8 * (k % 25); a YUYV frame is encoded here, so
    the check reads the grey level back from the published JPEG."""
    empty = tmp_path / 'none'
    empty.mkdir()
    bus = Bus(lcm_url, {'FRAME_DOWN': frame_event_t, 'HEARTBEAT': heartbeat_t})
    p = start(bin_path, run_dir, proc_env, lcm_url,
              'pixel_format = "YUYV";\nfps = 30;\nvision = "none";\njpeg_quality = 100;\n', empty)
    try:
        assert bus.wait('HEARTBEAT', lambda h: h.name == 'down', timeout=5)
        command(bus, camera_cmd_t.MODE_COLOR, 2)
        assert bus.wait('FRAME_DOWN', start=5, timeout=10), 'fewer than 6 frames'
        emu = (run_dir / 'uvc-emu.log').read_text()
        assert 'S_FMT asked 0x0 YUYV granted 640x480 YUYV' in emu or 'granted 640x480 YUYV' in emu, emu
        evs = bus.all('FRAME_DOWN')
        assert all(e.width == 640 and e.height == 480 for e in evs)
        # The frames' own times: two a second, as commanded.
        gaps = [(b.utime - a.utime) / 1e6 for a, b in zip(evs, evs[1:])]
        assert all(0.2 < g < 1.0 for g in gaps[1:]), gaps
        captures = []
        for e in evs:
            img = cv2.imdecode(np.frombuffer(bytes(e.data), np.uint8), cv2.IMREAD_GRAYSCALE)
            luma = float(np.median(img)) / 1.164 + 16  # OpenCV's YUYV to BGR is BT.601 studio range
            captures.append(int(round((luma - 20) / 8)) % 25)
        apart = sorted((b - a) % 25 for a, b in zip(captures, captures[1:]))
        assert apart[len(apart) // 2] >= 8, (captures, apart)
    finally:
        assert stop(p) == 0
        bus.close()
    streamed = [line for line in (run_dir / 'uvc-emu.log').read_text().splitlines() if line.startswith('STREAMON')]
    assert streamed == ['STREAMON 640x480 YUYV 30 fps'], streamed
