"""script/auv-calibrate (docs/calibration.md): each calibration recovers the true values a
simulated vehicle was given (sim.depth_a/b, sim.dvl_zero_heading/angle_to_forward,
sim.hydrophones; a camera drawn with known intrinsics and distortion; bench data of a known
cubic) within the tolerances its documentation states, from the log of the mission a team
would run; windows and known values come from the messages (mission time, SIM_TRUTH), the
way a team reads them off its tape and its notes. Bad input gives a clear error naming what
is missing and where."""
import math
import pathlib
import subprocess
import sys

import cv2
import lcm
import numpy as np
import pytest

import auv
import auvtools
import chessboard
import conftest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CALIBRATE = str(ROOT / 'script' / 'auv-calibrate')
MISSIONS = ROOT / 'script' / 'missions'
WARP = 8

# The configured values (config/vehicle.conf) and the true ones the simulator is given.
DEPTH_A, DEPTH_B = 0.43, 5.4                       # configured: a = 0.4, b = 5
ZERO_HEADING = -3 * math.pi / 4 + 0.05             # configured: -3 pi / 4
ANGLE_TO_FORWARD = 3 * math.pi / 4 - 0.04          # configured: 3 pi / 4
CONFIGURED_ARRAY = np.array([[0.15, 0, 0], [-0.15, 0.12, 0], [-0.15, -0.12, 0], [0, 0, -0.15]])
TRUE_ARRAY = CONFIGURED_ARRAY + np.array([[0, 0, 0], [0.010, -0.008, 0.005], [-0.006, 0.010, 0],
                                          [0.004, 0.005, -0.010]])
PINGER = (15, 8, -4)


def vec_text(v):
    return '[%s]' % ', '.join(repr(float(x)) for x in v)


def calibrate(*args):
    return subprocess.run([sys.executable, CALIBRATE] + [str(a) for a in args], capture_output=True, text=True,
                          timeout=600)


def snippet_values(snippet, *keys):
    """The snippet evaluated after config/vehicle.conf by auv-config: proves it is the
    project's language and gives the values it sets."""
    conf = snippet.parent / (snippet.stem + '-check.conf')
    conf.write_text('include "%s";\n%s' % (ROOT / 'config' / 'vehicle.conf', snippet.read_text()))
    cfg, _ = auvtools.load_config(conf)
    return [cfg[k] for k in keys]


def run_mission(logs, name, mission, sets):
    url = 'udpm://239.255.76.67:%d?ttl=0' % next(conftest._ports)
    cmd = [sys.executable, str(ROOT / 'script' / 'auv-run'), '--config', str(ROOT / 'config' / 'sim.conf'),
           '--mission', str(mission), '--warp', str(WARP), '--run', name, '--logs', str(logs), '--lcm-url', url,
           '--no-plot', '--set', 'devices.frontcam="off"', '--set', 'devices.downcam="off"']
    for s in sets:
        cmd += ['--set', s]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return logs / name


class Run:
    """A run's log read back: mission time from the first message's utime, as the tool counts it."""

    def __init__(self, run_dir):
        self.dir = run_dir
        self.log = run_dir / 'mission.lcmlog'
        got, bad = auvtools.read_channels(self.log, {'SIM_TRUTH': auv.sim_truth_t,
                                                     'BEHAVIOR_EVENT': auv.behavior_event_t}, who='test')
        assert bad == 0
        self.t0 = auvtools.first_utime(self.log)
        self.truth = [((m.utime - self.t0) * 1e-6, m) for m in got['SIM_TRUTH']]
        self.enters = [((m.utime - self.t0) * 1e-6, m.behavior) for m in got['BEHAVIOR_EVENT'] if m.kind == 'enter']
        ends = [(m.utime - self.t0) * 1e-6 for m in got['BEHAVIOR_EVENT'] if m.kind == 'mission_end']
        self.end = ends[-1] if ends else self.truth[-1][0]

    def window_of(self, k, skip, before_next=0.5):
        """From skip s after the k-th behavior entered to before_next s before the next one."""
        start = self.enters[k][0] + skip
        end = (self.enters[k + 1][0] if k + 1 < len(self.enters) else self.end) - before_next
        assert end > start + 5, (self.enters, k)
        return start, end

    def truth_in(self, window):
        return [m for t, m in self.truth if window[0] <= t <= window[1]]


@pytest.fixture(scope='module')
def logs(tmp_path_factory):
    return tmp_path_factory.mktemp('calibrate')


# ---------------------------------------------------------------- depth
@pytest.fixture(scope='module')
def depth_run(logs):
    return Run(run_mission(logs, 'depth', MISSIONS / 'calibrate-depth.auv',
                           ['sim.depth_a=%r' % DEPTH_A, 'sim.depth_b=%r' % DEPTH_B]))


def test_depth_recovers_the_transducers_scaling(depth_run, tmp_path):
    known = []
    for k in (0, 1):
        w = depth_run.window_of(k, skip=12)
        depth = float(np.mean([-m.position[2] for m in depth_run.truth_in(w)]))
        known += ['--known', '%.4f:%.2f-%.2f' % (depth, w[0], w[1])]
    p = calibrate('depth', depth_run.dir, *known, '--out', tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    a, b = snippet_values(tmp_path / 'depth.conf', 'depth.a', 'depth.b')
    # docs/calibration.md: a within 0.005 V, b within 1 %
    assert abs(a - DEPTH_A) < 0.005, (a, p.stdout)
    assert abs(b - DEPTH_B) < 0.01 * DEPTH_B, (b, p.stdout)
    report = (tmp_path / 'depth-report.txt').read_text()
    assert 'residual rms' in report and report.count('\n') >= 4


# ---------------------------------------------------------------- dvl
@pytest.fixture(scope='module')
def dvl_run(logs):
    return Run(run_mission(logs, 'dvl', MISSIONS / 'calibrate-dvl.auv',
                           ['sim.dvl_zero_heading=%r' % ZERO_HEADING, 'sim.dvl_angle_to_forward=%r' % ANGLE_TO_FORWARD]))


def test_dvl_recovers_heading_bias_and_mounting_angle(dvl_run, tmp_path):
    w = dvl_run.window_of(1, skip=5)
    inside = dvl_run.truth_in(w)
    start, end = inside[0].position, inside[-1].position
    assert math.hypot(end[0] - start[0], end[1] - start[1]) > 5  # a straight run of some metres
    # the vehicle's heading during the run, as a team reads it off the pool's tile lines with
    # the down camera: the velocity control nulls the sway the miscalibrated DVL reports, so
    # the vehicle crabs and its heading is not its course
    heading = math.atan2(np.mean([math.sin(m.heading) for m in inside]), np.mean([math.cos(m.heading) for m in inside]))
    p = calibrate('dvl', dvl_run.dir, '--track', '%.4f,%.4f:%.4f,%.4f' % (start[0], start[1], end[0], end[1]),
                  '--heading', '%.5f' % heading, '--window', '%.2f-%.2f' % w, '--out', tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    zero, angle = snippet_values(tmp_path / 'dvl.conf', 'dvl.zero_heading', 'dvl.angle_to_forward')
    # docs/calibration.md: each within 0.5 degree
    tol = math.radians(0.5)
    assert abs(math.remainder(zero - ZERO_HEADING, 2 * math.pi)) < tol, (zero, ZERO_HEADING, p.stdout)
    assert abs(math.remainder(angle - ANGLE_TO_FORWARD, 2 * math.pi)) < tol, (angle, ANGLE_TO_FORWARD, p.stdout)
    assert 'residual rms' in (tmp_path / 'dvl-report.txt').read_text()


# ---------------------------------------------------------------- hydrophones
@pytest.fixture(scope='module')
def hydrophone_run(logs):
    return Run(run_mission(logs, 'hydrophones', MISSIONS / 'calibrate-hydrophones.auv', [
        'sim.hydrophones={%s}' % ', '.join(vec_text(r) for r in TRUE_ARRAY),
        'pool.pinger=%s' % vec_text(PINGER), 'pool.pinger_period=0.5',
        'sim.start_position=[11, 5, -0.3]', 'dvl.start_pos=[11, 5, 0]']))


def test_hydrophones_recovers_the_arrays_offsets(hydrophone_run, tmp_path):
    p = calibrate('hydrophones', hydrophone_run.dir, '--pinger', ','.join(str(x) for x in PINGER),
                  '--out', tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    fitted = np.array(snippet_values(tmp_path / 'hydrophones.conf', 'acoustics.hydrophones')[0])
    # hydrophone 0 is the reference (docs/calibration.md); every other within 5 mm of the truth
    assert np.allclose(fitted[0], CONFIGURED_ARRAY[0])
    err = np.linalg.norm((fitted - fitted[0]) - (TRUE_ARRAY - TRUE_ARRAY[0]), axis=1)
    assert err.max() < 0.005, (err, p.stdout)
    report = (tmp_path / 'hydrophones-report.txt').read_text()
    before, after = (float(x) for x in
                     [l for l in report.splitlines() if l.startswith('residual rms')][0].split()[2:6:3])
    assert after < before / 3, report


# ---------------------------------------------------------------- camera
K = np.array([[430.0, 0, 322.0], [0, 425.0, 236.0], [0, 0, 1]])
DIST = np.array([-0.12, 0.03, 0.0005, -0.0003, 0.0])
SIZE = (640, 480)


@pytest.fixture(scope='module')
def chessboard_frames(tmp_path_factory):
    out = tmp_path_factory.mktemp('chessboard')
    camera = chessboard.Camera(K, DIST, SIZE)
    for i, (rvec, tvec) in enumerate(chessboard.poses(12, 9, 6, 0.03)):
        cv2.imwrite(str(out / ('frame%02d.png' % i)), camera.render(rvec, tvec, 9, 6, 0.03, seed=i))
    # and a frame without a board, which is named and left out
    cv2.imwrite(str(out / 'empty.png'), np.full((SIZE[1], SIZE[0]), 110, np.uint8))
    return out


def test_camera_recovers_intrinsics_and_distortion(chessboard_frames, tmp_path):
    p = calibrate('camera', chessboard_frames, '--pattern', '9x6', '--square', '0.03', '--camera', 'down',
                  '--out', tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    fx, fy, cx, cy, w, h = snippet_values(tmp_path / 'camera-down.conf', 'downcam.fx', 'downcam.fy', 'downcam.cx',
                                          'downcam.cy', 'downcam.calib_width', 'downcam.calib_height')
    # docs/calibration.md: focal lengths within 1 %, the centre within 3 pixels
    assert (w, h) == SIZE
    assert abs(fx - K[0, 0]) < 0.01 * K[0, 0] and abs(fy - K[1, 1]) < 0.01 * K[1, 1], p.stdout
    assert abs(cx - K[0, 2]) < 3 and abs(cy - K[1, 2]) < 3, p.stdout
    report = (tmp_path / 'camera-down-report.txt').read_text()
    assert 'empty.png: not used: no 9x6 chessboard found' in report
    # the distortion recovered moves image points as the true one does, within a pixel
    line = [l for l in report.splitlines() if l.startswith('distortion')][0].split()
    dist = np.array([float(x) for x in line[2::2]])
    grid = np.array([[x, y, 1.0] for x in np.linspace(-0.6, 0.6, 9) for y in np.linspace(-0.45, 0.45, 7)])
    true_px, _ = cv2.projectPoints(grid, np.zeros(3), np.zeros(3), K, DIST)
    fitted_K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    fitted_px, _ = cv2.projectPoints(grid, np.zeros(3), np.zeros(3), fitted_K, dist)
    assert np.abs(true_px - fitted_px).max() < 1.0, np.abs(true_px - fitted_px).max()
    rms = float([l for l in report.splitlines() if l.startswith('reprojection rms')][0].split()[2])
    assert rms < 0.3, report


def test_camera_refuses_too_few_frames(chessboard_frames, tmp_path):
    few = [chessboard_frames / 'frame00.png', chessboard_frames / 'frame01.png', chessboard_frames / 'empty.png']
    p = calibrate('camera', *few, '--pattern', '9x6', '--square', '0.03', '--out', tmp_path)
    assert p.returncode == 2
    assert '2 frame(s) with the chessboard found, 10 at least are needed (of 3 given)' in p.stderr
    assert 'empty.png: no 9x6 chessboard found' in p.stderr
    assert not (tmp_path / 'camera-front.conf').exists()


# ---------------------------------------------------------------- thruster
def test_thruster_recovers_a_known_cubic(tmp_path):
    c = (0.17, -0.0015, -6e-6)
    force = np.linspace(-17, 44, 120)
    volts = c[0] * force + c[1] * force ** 2 + c[2] * force ** 3
    volts += np.random.default_rng(3).normal(0, 0.01, volts.shape)
    data = tmp_path / 'bench.csv'
    data.write_text('# a bench of a known cubic\npwm_us,force_kgf\n' + ''.join(
        '%.3f,%.5f\n' % (1500 + v * 80, f / 9.80665) for f, v in zip(force, volts)))
    p = calibrate('thruster', data, '--out', tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    model, = snippet_values(tmp_path / 'thruster.conf', 'propulsion.thrust_model')
    assert model[0] == 0
    # docs/calibration.md: the fitted curve within 0.01 V of the true one over the range
    grid = np.linspace(-17, 44, 200)
    fitted = model[1] * grid + model[2] * grid ** 2 + model[3] * grid ** 3
    true = c[0] * grid + c[1] * grid ** 2 + c[2] * grid ** 3
    assert np.abs(fitted - true).max() < 0.01
    assert 'residual rms' in (tmp_path / 'thruster-report.txt').read_text()


# ---------------------------------------------------------------- bad input
def test_an_empty_log_is_named(tmp_path):
    log = tmp_path / 'mission.lcmlog'
    log.write_bytes(b'')
    p = calibrate('depth', log, '--known', '1:0-10', '--known', '2:10-20', '--out', tmp_path)
    assert p.returncode == 2
    assert p.stderr.strip() == 'auv-calibrate depth: %s: the log is empty' % log


def test_a_log_without_the_channel_needed_is_named(tmp_path):
    log = tmp_path / 'mission.lcmlog'
    ev = lcm.EventLog(str(log), 'w', overwrite=True)
    s = auv.vehicle_state_t()
    s.utime = 1_000_000
    ev.write_event(s.utime, 'STATE', s.encode())
    ev.close()
    for args, channel in ((['depth', log, '--known', '1:0-10', '--known', '2:10-20'], 'DEPTH'),
                          (['dvl', log, '--course', '0'], 'DVL'),
                          (['hydrophones', log, '--pinger', '1,2,-3', '--config', ROOT / 'config' / 'vehicle.conf'],
                           'PING')):
        p = calibrate(*args, '--out', tmp_path)
        assert p.returncode == 2, p.stdout + p.stderr
        assert 'no %s message in the log' % channel in p.stderr and str(log) in p.stderr, p.stderr


def test_a_depth_window_without_readings_is_named(depth_run, tmp_path):
    p = calibrate('depth', depth_run.dir, '--known', '1:5000-5010', '--known', '2:10-20', '--out', tmp_path)
    assert p.returncode == 2
    assert 'no DEPTH message between 5000 and 5010 s' in p.stderr
