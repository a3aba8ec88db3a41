"""auv-camera from a folder of rendered frames, a video file and the simulator's
channel, started and stopped by CAMERA_CMD; its FRAME_ events decoded with the
Python lcm module and the JPEGs with OpenCV; the V4L2 path's error with no device."""
import contextlib
import json
import os
import signal
import subprocess
import time

import cv2
import numpy as np
import pytest

from auv import camera_cmd_t, frame_event_t, heartbeat_t, log_entry_t, vehicle_state_t
from bus import Bus
from conftest import BUILD


@pytest.fixture(scope='module')
def frames(tmp_path_factory):
    """Eight labelled 640x480 frames from the benchmark's generator."""
    d = tmp_path_factory.mktemp('frames')
    gen = BUILD / 'bin' / 'auv-vision-gen'
    subprocess.run([str(gen), '--out', str(d), '--count', '8', '--seed', '3'], check=True)
    labels = [json.loads(line) for line in open(d / 'labels.jsonl')]
    os.remove(d / 'labels.jsonl')  # the folder holds images only
    return d, labels


def start_camera(bin_path, run_dir, proc_env, lcm_url, name, body):
    cfg = run_dir / 'camera.conf'
    cfg.write_text('%scam {\n%s}\n' % (name, body))
    return subprocess.Popen([bin_path('camera'), '--name', name, '--config', str(cfg), '--lcm-url', lcm_url],
                            env=proc_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop_process(p):
    p.send_signal(signal.SIGINT)
    try:
        return p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        return -1


def command(bus, camera, mode, rate=0.0, save=False):
    m = camera_cmd_t()
    m.utime = int(time.time() * 1e6)
    m.camera = camera
    m.mode = mode
    m.rate = rate
    m.save = save
    bus.publish('CAMERA_CMD', m)


def awake(bus, name):
    assert bus.wait('HEARTBEAT', lambda h: h.name == name, timeout=5), 'no heartbeat from %s' % name


def decode(ev):
    assert ev.encoding == 'jpeg' and ev.size == len(ev.data)
    img = cv2.imdecode(np.frombuffer(bytes(ev.data), np.uint8), cv2.IMREAD_UNCHANGED)
    assert img is not None
    return img


def test_folder_started_and_stopped_by_commands(bin_path, run_dir, proc_env, lcm_url, frames):
    folder, labels = frames
    bus = Bus(lcm_url, {'FRAME_FRONT': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'front',
                     'device = "%s";\nfps = 10;\njpeg_quality = 85;\n' % folder)
    try:
        awake(bus, 'front')
        time.sleep(0.5)
        assert bus.count('FRAME_FRONT') == 0, 'frames before any command'
        # Commands for the other camera leave this one asleep.
        command(bus, 'down', camera_cmd_t.MODE_COLOR, 20)
        time.sleep(0.4)
        assert bus.count('FRAME_FRONT') == 0

        command(bus, 'front', camera_cmd_t.MODE_COLOR, 20)
        assert bus.wait('FRAME_FRONT', lambda m: m.sequence == 9, timeout=5), 'fewer than 10 frames'
        evs = bus.all('FRAME_FRONT')
        assert [e.sequence for e in evs[:10]] == list(range(10))
        t = [tm for tm, _ in bus.timed('FRAME_FRONT')[:10]]
        assert 0.3 < t[-1] - t[0] < 3.0, 'not at the commanded 20 frames/s (9 intervals of 50 ms)'
        for ev in evs[:10]:
            assert ev.camera == 'front' and ev.channels == 3
            assert (ev.width, ev.height) == (640, 480)
            assert ev.size <= 60000
            img = decode(ev)
            assert img.shape == (480, 640, 3)
            # The folder in name order, again from the start after its end.
            truth = labels[ev.sequence % len(labels)]
            expected = [b for b in truth['bins'] if b['full']]
            assert len(ev.detections) >= len(expected)
            for b in expected:
                d = min(ev.detections, key=lambda d: np.hypot(*(np.array(d.center_px) - b['center_px'])))
                assert np.hypot(*(np.array(d.center_px) - b['center_px'])) < 3.0
                assert d.kind == 'bin' and 0 < d.score <= 1 and not d.has_position
            assert ev.n_detections == len(ev.detections)
        assert sum(len(e.detections) for e in evs[:8]) > 0, 'the frames hold bins'

        command(bus, 'front', camera_cmd_t.MODE_OFF)
        time.sleep(0.3)
        n = bus.count('FRAME_FRONT')
        time.sleep(0.7)
        assert bus.count('FRAME_FRONT') == n, 'frames after the stop command'

        # Again, grey and saved to the run directory.
        command(bus, 'front', camera_cmd_t.MODE_GREY, 20, save=True)
        got = bus.wait('FRAME_FRONT', lambda m: m.channels == 1, timeout=5, start=n)
        assert got
        img = decode(got[1])
        assert img.ndim == 2 and img.shape == (480, 640)
        command(bus, 'front', camera_cmd_t.MODE_OFF)
        time.sleep(0.3)
        saved = sorted(f for f in os.listdir(run_dir) if f.startswith('front-') and f.endswith('.jpg'))
        assert saved, 'no frames saved'
        assert cv2.imread(str(run_dir / saved[0]), cv2.IMREAD_UNCHANGED).ndim == 2
        assert not [e for e in bus.all('ERROR') if e.level >= log_entry_t.LEVEL_ERROR]
        # The heartbeat counts the frames published.
        hb = bus.wait('HEARTBEAT', lambda h: h.name == 'front' and
                      dict(zip(h.counter_names, h.counters)).get('frames', 0) >= 11, timeout=3)
        assert hb and hb[1].status == 'sleeping'
    finally:
        assert stop_process(p) == 0
        bus.close()


def test_video_file_and_positions_from_state(bin_path, run_dir, proc_env, lcm_url, frames):
    folder, labels = frames
    video = run_dir / 'dive.avi'
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'MJPG'), 10, (640, 480))
    for i in range(len(labels)):
        w.write(cv2.imread(str(folder / labels[i]['file'])))
    w.release()
    bus = Bus(lcm_url, {'FRAME_DOWN': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'down',
                     'device = "%s";\nloop = "off";\nmax_frame_bytes = 20000;\n' % video)
    try:
        awake(bus, 'down')
        s = vehicle_state_t()
        s.position = [1.0, 2.0, -2.58]
        s.heading = 0.5
        s.altitude = 2.0
        s.heading_valid = s.altitude_valid = True
        bus.publish('STATE', s)
        time.sleep(0.2)
        command(bus, 'down', camera_cmd_t.MODE_COLOR, 0)  # as fast as the file's 10 frames/s
        assert bus.wait('FRAME_DOWN', lambda m: m.sequence == len(labels) - 1, timeout=5)
        time.sleep(0.5)
        evs = bus.all('FRAME_DOWN')
        assert len(evs) == len(labels), 'a file played once with loop off'
        for ev in evs:
            assert ev.size <= 20000  # quality, then size, lowered to fit
            img = decode(ev)
            assert img.shape[:2] == (ev.height, ev.width)
            for d in ev.detections:
                assert d.has_position
                assert d.position_world[2] == pytest.approx(-4.58)
                assert d.position_vehicle[2] == pytest.approx(-2.0)
                # Within the footprint of the view from 2 m.
                assert np.hypot(d.position_vehicle[0], d.position_vehicle[1]) < 2.5
        assert sum(len(e.detections) for e in evs) > 0
        assert bus.wait('HEARTBEAT', lambda h: h.name == 'down' and h.status == 'end of source', timeout=3)
    finally:
        assert stop_process(p) == 0
        bus.close()


def publish_sim_frame(bus, seq, payload, width=640, height=480):
    """A frame of the down camera on the simulator's channel, as auv-sim sends it."""
    m = frame_event_t()
    m.utime = int(time.time() * 1e6)
    m.camera = 'down'
    m.sequence = seq
    m.width, m.height, m.channels = width, height, 3
    m.encoding = 'jpeg'
    m.data = payload
    m.size = len(payload)
    bus.publish('SIM_FRAME_DOWN', m)


def frame_with_a_bin(folder, labels):
    """The first generated frame with a whole bin in view: its label and its JPEG bytes."""
    label = next(l for l in labels if any(b['full'] for b in l['bins']))
    return label, open(folder / label['file'], 'rb').read()


@contextlib.contextmanager
def down_camera_on_sim(bin_path, run_dir, proc_env, lcm_url):
    """The down camera on the simulator's frames (source "sim"), awake, with a Bus of its
    FRAME_DOWN, HEARTBEAT and ERROR (the bus yielded); after, its clean exit asserted."""
    bus = Bus(lcm_url, {'FRAME_DOWN': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'down', 'source = "sim";\n')
    try:
        awake(bus, 'down')
        yield bus
    finally:
        assert stop_process(p) == 0
        bus.close()


def test_frames_from_the_simulator(bin_path, run_dir, proc_env, lcm_url, frames):
    folder, labels = frames
    with down_camera_on_sim(bin_path, run_dir, proc_env, lcm_url) as bus:
        with_bins, data = frame_with_a_bin(folder, labels)

        def sim_frame(seq, payload):
            publish_sim_frame(bus, seq, payload)

        sim_frame(0, data)
        time.sleep(0.3)
        assert bus.count('FRAME_DOWN') == 0, 'a frame while the camera is off'
        command(bus, 'down', camera_cmd_t.MODE_COLOR, 0)
        time.sleep(0.2)
        sim_frame(1, b'\xff\xd8 not a jpeg')
        assert bus.wait('ERROR', lambda e: e.where == 'SIM_FRAME_DOWN' and 'does not decode' in e.message,
                        timeout=3)
        sim_frame(2, data)
        got = bus.wait('FRAME_DOWN', timeout=3)
        assert got, 'no frame event for the simulator frame'
        ev = got[1]
        centre = next(b for b in with_bins['bins'] if b['full'])['center_px']
        assert any(np.hypot(*(np.array(d.center_px) - centre)) < 3 for d in ev.detections)
        command(bus, 'down', camera_cmd_t.MODE_OFF)
        time.sleep(0.2)
        sim_frame(3, data)
        time.sleep(0.3)
        assert bus.count('FRAME_DOWN') == 1


def test_missing_v4l2_device_is_named_and_retried(bin_path, run_dir, proc_env, lcm_url):
    device = '/dev/video-auv-test-missing'
    bus = Bus(lcm_url, {'FRAME_FRONT': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'front',
                     'device = "%s";\nretry_min = 0.2;\nretry_max = 0.8;\n' % device)
    try:
        awake(bus, 'front')
        assert not bus.all('ERROR'), 'the device is opened only when a command starts the camera'
        command(bus, 'front', camera_cmd_t.MODE_COLOR, 10)
        assert bus.wait('HEARTBEAT', lambda h: h.name == 'front' and h.status == 'no device', timeout=4)
        time.sleep(1.6)
        errs = [(t, e) for t, e in bus.timed('ERROR') if e.where == device]
        assert len(errs) >= 3, 'not retried'
        assert 'no such video device' in errs[0][1].message and 'retrying in 0.2 s' in errs[0][1].message
        assert 'retrying in 0.4 s' in errs[1][1].message and 'retrying in 0.8 s' in errs[2][1].message
        assert errs[2][0] - errs[1][0] > errs[1][0] - errs[0][0] > 0.1, 'no backoff'
        assert p.poll() is None, 'the process stopped'
        command(bus, 'front', camera_cmd_t.MODE_OFF)
        time.sleep(0.2)
        n = len([e for e in bus.all('ERROR') if e.where == device])
        time.sleep(1.2)
        assert len([e for e in bus.all('ERROR') if e.where == device]) == n, 'retried after the stop'
        assert bus.count('FRAME_FRONT') == 0
    finally:
        assert stop_process(p) == 0
        err = p.stderr.read()
        assert device in err  # errors go to stderr too
        bus.close()


def test_bad_configuration(bin_path, run_dir, proc_env, lcm_url):
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'front', 'vision = "faces";\ndevice = "x";\n')
    assert p.wait(5) == 78
    assert 'frontcam.vision' in p.stderr.read()
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'down', 'fps = 10;\n')
    assert p.wait(5) == 78
    assert 'downcam.device' in p.stderr.read()


def test_device_that_is_not_a_camera(bin_path, run_dir, proc_env, lcm_url):
    bus = Bus(lcm_url, {'FRAME_DOWN': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'down', 'device = "/dev/null";\nretry_min = 5;\n')
    try:
        awake(bus, 'down')
        command(bus, 'down', camera_cmd_t.MODE_GREY, 5)
        got = bus.wait('ERROR', lambda e: e.where == '/dev/null', timeout=4)
        assert got and 'cannot open the V4L2 device' in got[1].message
        assert p.poll() is None
    finally:
        assert stop_process(p) == 0
        bus.close()


def test_bad_frames_from_the_simulator_are_named_and_skipped(bin_path, run_dir, proc_env, lcm_url, frames):
    """A JPEG cut short, one with bytes overwritten, a frame of another size than it
    says, a zero-sized one: each an ERROR naming the camera and the frame, and the
    next good frame is still detected (the process goes on)."""
    folder, labels = frames
    with down_camera_on_sim(bin_path, run_dir, proc_env, lcm_url) as bus:
        with_bins, data = frame_with_a_bin(folder, labels)

        def sim_frame(seq, payload, width=640, height=480):
            publish_sim_frame(bus, seq, payload, width, height)

        command(bus, 'down', camera_cmd_t.MODE_COLOR, 0)
        time.sleep(0.2)
        corrupt = bytearray(data)
        corrupt[len(data) // 3:len(data) // 3 + 400] = bytes(range(256)) + bytes(144)
        cases = [(10, data[:len(data) // 2], 640, 480, 'cut short'),
                 (11, data, 320, 240, '640x480 pixels where the frame says 320x240'),
                 (12, b'', 0, 0, '0x0 pixels'),
                 (13, b'', 640, 480, 'no bytes')]
        for seq, payload, w, h, why in cases:
            sim_frame(seq, payload, w, h)
            err = bus.wait('ERROR', lambda e, seq=seq: e.where == 'SIM_FRAME_DOWN' and 'frame %d ' % seq in e.message,
                           timeout=3)
            assert err, 'no error for frame %d (%s)' % (seq, why)
            assert 'camera down' in err[1].message and why in err[1].message, err[1].message
        # Overwritten bytes with the markers intact decode to a damaged picture:
        # detected on like any other (no crash), then a good frame is found.
        assert bus.count('FRAME_DOWN') == 0, 'a frame event for a bad frame'
        sim_frame(14, bytes(corrupt))
        assert bus.wait('FRAME_DOWN', timeout=3), 'no frame event after a damaged frame'
        sim_frame(15, data)
        got = bus.wait('FRAME_DOWN', start=1, timeout=3)
        assert got, 'no frame event for the good frame after the bad ones'
        centre = next(b for b in with_bins['bins'] if b['full'])['center_px']
        assert any(np.hypot(*(np.array(d.center_px) - centre)) < 3 for d in got[1].detections)


def test_bad_files_in_a_folder_are_named_and_skipped(bin_path, run_dir, proc_env, lcm_url, frames, tmp_path):
    """A JPEG cut short and one whose header claims 60000x40000 pixels among good
    frames: an ERROR naming each file, and the good frames still come."""
    folder, labels = frames
    d = tmp_path / 'mixed'
    d.mkdir()
    good = open(folder / labels[0]['file'], 'rb').read()
    (d / 'a_good.jpg').write_bytes(good)
    (d / 'b_cut.jpg').write_bytes(good[:len(good) // 2])
    bomb = bytearray(good)
    i = bomb.index(b'\xff\xc0')
    bomb[i + 5:i + 9] = (40000).to_bytes(2, 'big') + (60000).to_bytes(2, 'big')
    (d / 'c_huge.jpg').write_bytes(bytes(bomb))
    bus = Bus(lcm_url, {'FRAME_FRONT': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'front', 'device = "%s";\nfps = 10;\n' % d)
    try:
        awake(bus, 'front')
        command(bus, 'front', camera_cmd_t.MODE_COLOR, 20)
        for name, why in (('b_cut.jpg', 'cut short'), ('c_huge.jpg', '60000x40000 pixels in its header')):
            err = bus.wait('ERROR', lambda e, n=name: e.where.endswith(n), timeout=5)
            assert err and why in err[1].message, err and err[1].message
        assert bus.wait('FRAME_FRONT', lambda m: m.sequence == 2, timeout=5), 'the good frame did not keep coming'
    finally:
        assert stop_process(p) == 0
        bus.close()


def test_frames_travel_on_their_own_group(bin_path, run_dir, proc_env, lcm_url, frames):
    """The camera hears the simulator's frames and publishes its events on the frames'
    group (the bus's next port): a process on the main group, subscribed to every
    channel, hears the camera's heartbeat and never a frame."""
    import lcm
    import threading
    import auvtools
    folder, labels = frames
    assert auvtools.frames_url(lcm_url) != lcm_url
    heard, stop = {}, threading.Event()
    main = lcm.LCM(lcm_url)
    main.subscribe('.*', lambda ch, data: heard.__setitem__(ch, heard.get(ch, 0) + 1))
    listener = threading.Thread(target=lambda: [main.handle_timeout(20) for _ in iter(stop.is_set, True)],
                                daemon=True)
    listener.start()
    bus = Bus(lcm_url, {'FRAME_DOWN': frame_event_t, 'HEARTBEAT': heartbeat_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'down', 'source = "sim";\n')
    try:
        awake(bus, 'down')
        command(bus, 'down', camera_cmd_t.MODE_COLOR, 0)
        time.sleep(0.2)
        _, data = frame_with_a_bin(folder, labels)
        for seq in range(5):
            publish_sim_frame(bus, seq, data)
            time.sleep(0.05)
        assert bus.wait('FRAME_DOWN', lambda m: m.sequence == 4, timeout=5), 'the camera\'s events never came'
        time.sleep(0.3)
    finally:
        assert stop_process(p) == 0
        bus.close()
        stop.set()
        listener.join(1)
    assert heard.get('HEARTBEAT', 0) > 0 and heard.get('CAMERA_CMD', 0) == 1, heard
    assert not [ch for ch in heard if 'FRAME' in ch], 'frames on the main group: %s' % heard
