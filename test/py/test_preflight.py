"""script/auv-run --preflight on the simulated vehicle (docs/preflight.md): a clean vehicle
passes every check; a fault the simulator plays (the DVL without bottom lock) fails its
check and the run exits 1 naming it; an unknown configuration key fails the configuration
check; the table's format. The checks judge the messages' content and utime, so the warp
changes how long a run takes, not its verdict."""
import os
import re
import subprocess
import sys

from conftest import ROOT

import preflight  # script/lib, on the path from conftest

RUN = os.path.join(ROOT, 'script', 'auv-run')
ROW = re.compile(r'^(\S(?:.*\S)?)\s{2,}(pass|warn|FAIL)\s{2,}(\S.*)$')
DEVICE_ROWS = ['processes', 'dac', 'switches', 'leak', 'battery', 'depth', 'dvl', 'altimeter', 'acoustics', 'camera front', 'camera down']
EVERY_ROW = ['configuration', 'log disk'] + DEVICE_ROWS + ['clock']


def run_preflight(tmp_path, lcm_url, *sets, config='sim.conf', warp=4):
    cmd = [sys.executable, RUN, '--preflight', '--config', os.path.join(ROOT, 'config', config), '--warp', str(warp),
           '--run', 'pf', '--logs', str(tmp_path / 'logs'), '--lcm-url', lcm_url]
    for s in sets:
        cmd += ['--set', s]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout + p.stderr, tmp_path / 'logs' / 'pf'


def rows_of(out):
    """{check: (result, detail)} from the table in the output, and the table's lines in order."""
    lines = out.splitlines()
    head = [i for i, l in enumerate(lines) if re.match(r'^check\s{2,}result\s{2,}detail$', l)]
    assert len(head) == 1, out
    rows, names = {}, []
    for line in lines[head[0] + 1:]:
        if line.startswith('preflight: '):
            break
        m = ROW.match(line)
        assert m, 'not a table row: %r\n%s' % (line, out)
        rows[m.group(1)] = (m.group(2), m.group(3))
        names.append(m.group(1))
    return rows, names


def test_a_clean_simulated_vehicle_passes_every_check(tmp_path, lcm_url):
    status, out, run_dir = run_preflight(tmp_path, lcm_url)
    assert status == 0, out
    rows, names = rows_of(out)
    assert names == EVERY_ROW, out
    for name in EVERY_ROW:
        if name not in ('clock', 'switches'):  # this computer may have no NTP: a warning, not a failure
            assert rows[name][0] == 'pass', (name, out)
    assert re.search(r'bottom lock in \d+', rows['dvl'][1]), out
    # The simulator's mission switch is on from the start (config/sim.conf): said, not failed.
    assert rows['switches'][0] == 'warn' and rows['switches'][1].startswith('kill switch in, mission switch on'), out
    assert rows['leak'][1].startswith('dry'), out
    assert re.match(r'1[56]\.\d\d V \(the warning level 14\.40 V, surfacing 13\.60 V\)$', rows['battery'][1]), out
    assert 'preflight: every required check passed' in out
    # Kept in the run directory, and nothing left running.
    assert (run_dir / 'preflight.txt').read_text().splitlines()[0].startswith('check ')
    from runkit import processes_of
    assert processes_of(run_dir) == []


def failing(tmp_path, lcm_url, check, *sets):
    """A preflight without the cameras that must fail exactly the one check, and say so last:
    {check: (result, detail)}."""
    status, out, _ = run_preflight(tmp_path, lcm_url, 'devices.frontcam="off"', 'devices.downcam="off"', *sets)
    rows, names = rows_of(out)
    assert status == 1 and rows[check][0] == 'FAIL', out
    assert out.rstrip().splitlines()[-1] == 'preflight: FAILED: %s' % check, out
    assert 'camera front' not in names  # off in the configuration: not checked
    return rows, out


def test_the_dvl_without_bottom_lock_fails_the_dvl_check(tmp_path, lcm_url):
    rows, out = failing(tmp_path, lcm_url, 'dvl', 'sim.dvl_dropout=1')
    assert 'bottom lock in 0' in rows['dvl'][1], out
    for name in ('dac', 'depth', 'altimeter', 'processes', 'configuration'):
        assert rows[name][0] == 'pass', (name, out)


def test_a_leak_fails_the_leak_check(tmp_path, lcm_url):
    rows, out = failing(tmp_path, lcm_url, 'leak', 'sim.leak_at=0')
    assert rows['leak'][1].startswith('wet (safety.leak_input DI2)'), out
    # The arming process's reason; disarmed, a mission would not go: no warning.
    assert rows['switches'] == ('pass', 'kill switch in, mission switch on; arming disarmed (leak: the vehicle does '
                                        'not arm)'), out


def test_a_low_battery_fails_the_battery_check(tmp_path, lcm_url):
    rows, out = failing(tmp_path, lcm_url, 'battery', 'sim.battery_start=14')
    assert rows['battery'][1].endswith(': below the warning level, charge it before a dive'), out


def test_a_dac_module_that_does_not_answer_fails_the_dac_check_and_the_depth_behind_it(tmp_path, lcm_url):
    status, out, _ = run_preflight(tmp_path, lcm_url, 'dac.device="tcp://127.0.0.1:1"', 'devices.frontcam="off"',
                                   'devices.downcam="off"')
    rows, _ = rows_of(out)
    assert status == 1, out
    assert rows['dac'] == ('FAIL', 'tcp://127.0.0.1:1 does not answer (dac says reconnecting)'), out
    assert rows['depth'][0] == 'FAIL' and 'none valid' in rows['depth'][1], out
    for name in ('switches', 'leak', 'battery'):  # the arming process's inputs are the module's
        assert rows[name] == ('FAIL', 'unknown: the DAC module does not answer (dac says reconnecting)'), out
    assert out.rstrip().splitlines()[-1] == 'preflight: FAILED: dac, switches, leak, battery, depth', out


def test_an_unknown_configuration_key_fails_the_configuration_check(tmp_path, lcm_url):
    rows, out = failing(tmp_path, lcm_url, 'configuration', 'frontcam.brightnes=0.5')
    assert 'frontcam.brightnes (did you mean frontcam.brightness?)' in rows['configuration'][1], out


def test_a_configuration_that_does_not_evaluate_fails_its_row(tmp_path, lcm_url):
    status, out, _ = run_preflight(tmp_path, lcm_url, 'depth.a=nosuchname')
    assert status == 1, out
    rows, names = rows_of(out)
    assert names == ['configuration'] and rows['configuration'][0] == 'FAIL', out
    assert 'nosuchname' in rows['configuration'][1], out


def test_every_key_of_the_vehicles_configurations_is_in_the_reference():
    """What the configuration check stands on: the reference (docs/config) lists every key
    the shipped configurations set, and finds a typo with what was meant."""
    import auvtools
    known = preflight.documented_keys()
    for name in ('vehicle.conf', 'sim.conf', 'sim-hard.conf'):
        cfg, _ = auvtools.load_config(os.path.join(ROOT, 'config', name))
        assert preflight.unknown_keys(cfg, known) == [], name
    assert preflight.unknown_keys({'propulsoin.kp_depth': 1, 'realtime.dvll': 20, 'dvl.zero_heading': 0}, known) == [
        'propulsoin.kp_depth (no section propulsoin; did you mean propulsion?)',
        'realtime.dvll (did you mean realtime.dvl?)']


def test_the_table_format():
    rows = [preflight.Row('dvl', preflight.FAIL, 'no bottom lock'),
            preflight.Row('camera front', preflight.PASS, 'frame 0'),
            preflight.Row('clock', preflight.WARN, 'not synchronized')]
    assert preflight.table(rows).splitlines() == [
        'check         result  detail',
        'dvl           FAIL    no bottom lock',
        'camera front  pass    frame 0',
        'clock         warn    not synchronized']
    assert preflight.verdict(rows) == (1, 'preflight: FAILED: dvl')
    assert preflight.verdict(rows[1:]) == (0, 'preflight: every required check passed (warnings: clock)')


def v4l2_down_camera(tmp_path, body):
    """--set arguments that put the down camera on the emulated UVC webcam (test/emu/uvc_camera.c,
    preloaded into that one process through launch.downcam) with the given settings."""
    import cv2
    import numpy as np
    from conftest import BUILD
    emu = BUILD / 'lib' / 'auv-uvc-emu.so'
    assert emu.exists(), '%s is not built (make)' % emu
    frames = tmp_path / 'frames'
    frames.mkdir(parents=True)
    ok, jpeg = cv2.imencode('.jpg', np.full((480, 640, 3), 90, np.uint8))
    assert ok
    (frames / '00.jpg').write_bytes(jpeg.tobytes())
    launch = 'env LD_PRELOAD=%s AUV_UVC_EMU_DEVICE=/dev/video-auv-emu0 AUV_UVC_EMU_FRAMES=%s' % (emu, frames)
    return ['launch.downcam="%s"' % launch, 'downcam.source="device"', 'downcam.device="/dev/video-auv-emu0"',
            'devices.frontcam="off"'] + ['downcam.%s' % s for s in body]


def test_a_v4l2_camera_passes_with_what_it_asked_and_fails_with_less(tmp_path, lcm_url):
    """The camera row reads what the driver granted from the camera's own log and compares it
    with what the configuration asked: the emulated webcam has 320x240 YUYV at 15 frames a
    second, but not 800x600, and gives 10 frames a second when asked for 12."""
    sets = v4l2_down_camera(tmp_path / 'a', ['width=320', 'height=240', 'pixel_format="YUYV"', 'fps=15'])
    status, out, _ = run_preflight(tmp_path / 'a', lcm_url, *sets)
    rows, _ = rows_of(out)
    assert rows['camera down'] == ('pass', '/dev/video-auv-emu0: granted 320x240 YUYV at 15 frames a second; '
                                           'frame 0, 320x240 jpeg'), out
    assert status == 0, out
    sets = v4l2_down_camera(tmp_path / 'b', ['width=800', 'height=600', 'pixel_format="MJPG"', 'fps=12'])
    status, out, _ = run_preflight(tmp_path / 'b', lcm_url, *sets)
    rows, _ = rows_of(out)
    assert status == 1, out
    assert rows['camera down'][0] == 'FAIL', out
    assert rows['camera down'][1].endswith(': size 800x600 asked, 12 frames a second asked'), out
    assert out.rstrip().splitlines()[-1] == 'preflight: FAILED: camera down', out
