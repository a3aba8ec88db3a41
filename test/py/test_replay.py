"""Replay into one process alone (script/auv-replay, docs/running.md, Replay): a demo run
recorded once under auv-run on the simulator, then each process replayed from the run
directory alone, identical; the serial devices from their raw recordings; what-ifs
(a changed gain, calibration or mission) report where the outputs diverge; logs made
with other message definitions are refused by channel and fingerprint; lcm-logplayer
plays the run into a live behavior process and into lcm-spy under a virtual X server."""
import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import time

import lcm
import pytest

import auv
import auvtools
from conftest import BUILD

ROOT = pathlib.Path(__file__).resolve().parents[2]
REPLAY = str(ROOT / 'script' / 'auv-replay')
PROCS = ('behavior', 'propulsion', 'depth', 'dvl', 'altimeter', 'acoustics', 'dac', 'front', 'down')
RAW = {'dvl': 'dvl-raw.pd0', 'altimeter': 'altimeter-raw.bin', 'acoustics': 'acoustics-raw.bin'}


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    """The demo mission at warp 5, every serial line's raw bytes recorded too."""
    logs = tmp_path_factory.mktemp('replay-demo')
    url = 'udpm://239.255.76.67:%d?ttl=0' % (29000 + (os.getpid() % 500) * 2)
    cmd = [sys.executable, str(ROOT / 'script' / 'auv-run'), '--config', str(ROOT / 'config' / 'sim.conf'),
           '--mission', str(ROOT / 'script' / 'missions' / 'demo.auv'), '--warp', '5', '--run', 'demo',
           '--logs', str(logs), '--lcm-url', url, '--no-plot']
    for proc, name in RAW.items():
        cmd += ['--set', '%s.output="%s"' % (proc, name)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return logs / 'demo'


def replay(log, *args, timeout=300):
    return subprocess.run([sys.executable, REPLAY, str(log)] + [str(a) for a in args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize('proc', PROCS)
def test_each_process_replays_the_demo_identical(demo, proc):
    p = replay(demo / 'mission.lcmlog', '--proc', proc)
    assert p.returncode == 0, p.stdout + p.stderr
    m = re.match(r'identical \((\d+) (outputs|decisions)', p.stdout)
    assert m, p.stdout
    # The front camera is never turned on in the demo; every other process has work.
    if proc != 'front':
        assert int(m.group(1)) > 10, p.stdout


def test_replay_needs_only_the_run_directory(demo, tmp_path):
    """The run directory moved elsewhere (the configuration the simulator wrote is in
    run.conf, the start arguments in <name>.args): the replay is the same. With the
    configuration files changed since, the run's configuration as evaluated
    (config.replay.conf, every value exact) is used, and the replay is the same too."""
    moved = tmp_path / 'moved'
    shutil.copytree(demo, moved, ignore=shutil.ignore_patterns('*.fifo', 'dev'))
    p = replay(moved / 'mission.lcmlog', '--proc', 'dvl')
    assert p.returncode == 0 and p.stdout.startswith('identical ('), p.stdout + p.stderr
    with open(moved / 'run.conf', 'a') as f:
        f.write('propulsion { kp_depth = 9; }\ndvl { zero_heading = 0.3; }\n')
    for proc in ('propulsion', 'dvl'):
        p = replay(moved / 'mission.lcmlog', '--proc', proc)
        assert p.returncode == 0, p.stdout + p.stderr
        assert 'configuration files have changed' in p.stdout and 'identical (' in p.stdout


@pytest.mark.parametrize('proc', sorted(RAW))
def test_serial_devices_replay_from_their_raw_recordings(demo, proc):
    raw = demo / RAW[proc]
    assert raw.stat().st_size > 0
    p = replay(demo / 'mission.lcmlog', '--proc', proc, '--raw')
    assert p.returncode == 0, p.stdout + p.stderr
    assert 'from the raw recording' in p.stdout and 'identical (' in p.stdout


def test_a_raw_recording_that_differs_is_found(demo, tmp_path):
    """One byte of the DVL's raw recording changed: the ensemble fails its checksum and
    the outputs differ from there."""
    data = bytearray((demo / RAW['dvl']).read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / 'bad.pd0'
    bad.write_bytes(bytes(data))
    p = replay(demo / 'mission.lcmlog', '--proc', 'dvl', '--raw', bad)
    assert p.returncode == 1, p.stdout + p.stderr
    assert 'first difference at output' in p.stdout


def test_a_changed_gain_reports_its_divergence_and_is_plotted(demo, tmp_path):
    out = tmp_path / 'what-if.lcmlog'
    p = replay(demo / 'mission.lcmlog', '--proc', 'propulsion', '--set', 'propulsion.kp_depth=8', '--out', out)
    assert p.returncode == 1, p.stdout + p.stderr
    assert 'first difference at output' in p.stdout and 'what-if (open loop' in p.stdout
    rows = {(m.group(1), m.group(2)): (int(m.group(3)), float(m.group(4)), float(m.group(5)), float(m.group(6)))
            for m in re.finditer(r'^(\w+)\s+(\S+)\s+(\d+)\s+([-\d.e+]+)\s+([-\d.]+)\s+([-\d.]+)$', p.stdout, re.M)}
    n, largest, first, last = rows[('THRUST', 'wrench[2]')]
    assert n > 100 and largest > 1 and 0 < first < last
    thrusts = [auv.thrust_t.decode(e.data) for e in lcm.EventLog(str(out), 'r') if e.channel == 'THRUST']
    assert len(thrusts) > 1000
    png = tmp_path / 'what-if.png'
    plot = subprocess.run([sys.executable, str(ROOT / 'script' / 'auv-plot'), str(demo / 'mission.lcmlog'), '-o', str(png),
                           '--beside', str(out)], capture_output=True, text=True, timeout=120)
    assert plot.returncode == 0, plot.stderr
    assert png.stat().st_size > 50_000


def test_the_same_gain_is_no_divergence(demo):
    p = replay(demo / 'mission.lcmlog', '--proc', 'propulsion', '--set', 'propulsion.kp_depth=4')
    assert p.returncode == 0 and p.stdout.startswith('identical ('), p.stdout + p.stderr


def test_a_changed_calibration_of_the_depth_sensor(demo):
    p = replay(demo / 'mission.lcmlog', '--proc', 'depth', '--set', 'depth.a=0.1')
    assert p.returncode == 1, p.stdout + p.stderr
    m = re.search(r'^DEPTH\s+depth\s+(\d+)\s+([\d.e+-]+)', p.stdout, re.M)
    assert m and int(m.group(1)) > 100 and float(m.group(2)) > 0, p.stdout


def test_a_changed_mission_for_the_behavior(demo):
    p = replay(demo / 'mission.lcmlog', '--mission', ROOT / 'script' / 'missions' / 'waypoint.auv')
    assert p.returncode == 1, p.stdout + p.stderr
    assert 'first difference at decision' in p.stdout and 'what-if' in p.stdout


def rewrite_log(src, dst, channel, change):
    w = lcm.EventLog(str(dst), 'w', overwrite=True)
    for e in lcm.EventLog(str(src), 'r'):
        w.write_event(e.timestamp, e.channel, change(e.data) if e.channel == channel else e.data)
    w.close()


def run_copy(demo, tmp_path):
    copy = tmp_path / 'run'
    shutil.copytree(demo, copy, ignore=shutil.ignore_patterns('*.fifo', 'dev', 'mission.lcmlog'))
    return copy


def test_a_log_of_other_message_definitions_is_refused_by_channel_and_type(demo, tmp_path):
    """STATE written with another definition (its fingerprint differs): the propulsion's
    replay names the channel and the fingerprint rather than decode it."""
    copy = run_copy(demo, tmp_path)
    rewrite_log(demo / 'mission.lcmlog', copy / 'mission.lcmlog', 'STATE', lambda d: bytes(8) + d[8:])
    p = replay(copy / 'mission.lcmlog', '--proc', 'propulsion')
    assert p.returncode == 2, p.stdout + p.stderr
    assert 'other message definitions' in p.stderr and 'STATE' in p.stderr and '0000000000000000' in p.stderr
    # The behavior reads STATE too, from the log itself.
    p = replay(copy / 'mission.lcmlog')
    assert p.returncode == 2 and 'STATE' in p.stderr, p.stdout + p.stderr


def test_a_message_missing_from_the_log_is_said(demo, tmp_path):
    """The journal names every message the process handled; one the log lacks is reported."""
    copy = run_copy(demo, tmp_path)
    w = lcm.EventLog(str(copy / 'mission.lcmlog'), 'w', overwrite=True)
    waypoints = [e.data for e in lcm.EventLog(str(demo / 'mission.lcmlog'), 'r') if e.channel == 'WAYPOINT']
    gone = waypoints[len(waypoints) // 2]  # one the propulsion surely heard (with every copy of it)
    for e in lcm.EventLog(str(demo / 'mission.lcmlog'), 'r'):
        if not (e.channel == 'WAYPOINT' and e.data == gone):
            w.write_event(e.timestamp, e.channel, e.data)
    w.close()
    p = replay(copy / 'mission.lcmlog', '--proc', 'propulsion')
    assert 'not in the log' in p.stdout and 'WAYPOINT' in p.stdout, p.stdout + p.stderr


def test_lcm_logplayer_plays_the_run_into_a_live_behavior(demo, tmp_path, lcm_url, bin_path):
    """lcm-logplayer publishes the recorded run on a bus at 5 times its recorded pace; a
    behavior process whose clock follows the messages (AUV_CLOCK=replay) hears it live
    and makes the recorded decisions."""
    args = json.loads((demo / 'behavior.args').read_text())
    out = tmp_path / 'live.lcmlog'
    # lcm-logplayer plays the one log onto one bus: the behavior hears the frames there too.
    env = dict(os.environ, AUV_CLOCK='replay', AUV_RUN_DIR=str(tmp_path), LCM_DEFAULT_URL=lcm_url, AUV_JOURNAL='0',
               AUV_FRAMES_URL=lcm_url)
    env.pop('AUV_WARP', None)
    behavior = subprocess.Popen([bin_path('behavior')] + args + ['--replay-out', str(out)],
                                env=env, cwd=str(demo), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(0.5)
    player = subprocess.run(['lcm-logplayer', '-s', '5', '-e', '^(TICK|STATE|FRAME_FRONT|FRAME_DOWN|PING|ARMING|DROPPER_STATUS|HEARTBEAT)$', '-l',
                             lcm_url, str(demo / 'mission.lcmlog')], capture_output=True, text=True, timeout=120)
    assert player.returncode == 0, player.stderr
    try:
        behavior.wait(timeout=30)
    finally:
        if behavior.poll() is None:
            behavior.terminate()
            behavior.wait()
    chans = ('WAYPOINT', 'CAMERA_CMD', 'DROPPER', 'BEHAVIOR_EVENT')
    recorded = [(e.channel, e.data) for e in lcm.EventLog(str(demo / 'mission.lcmlog'), 'r') if e.channel in chans]
    live = [(e.channel, e.data) for e in lcm.EventLog(str(out), 'r') if e.channel in chans]
    assert len(recorded) > 50 and live == recorded


def udp_ports_of(pid):
    """The local ports of the UDP sockets process pid holds (/proc: its fds' inodes in net/udp, udp6)."""
    inodes = set()
    for fd in os.listdir('/proc/%d/fd' % pid):
        try:
            link = os.readlink('/proc/%d/fd/%s' % (pid, fd))
        except OSError:
            continue
        if link.startswith('socket:['):
            inodes.add(link[8:-1])
    ports = set()
    for table in ('udp', 'udp6'):  # Java's sockets are IPv6 ones, IPv4 groups and all
        with open('/proc/%d/net/%s' % (pid, table)) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[9] in inodes:
                    ports.add(int(cols[1].split(':')[-1], 16))
    return ports


def start_xvfb(tmp_path):
    """A virtual X server (Debian's xvfb) on a free display: (process, DISPLAY)."""
    if not shutil.which('Xvfb'):
        pytest.fail('Xvfb is missing: make deps installs Debian\'s xvfb')
    r, w = os.pipe()
    # -noreset: an X server resets when its last client leaves, and would then write the display
    # number again, to a pipe long closed, and die of it
    x = subprocess.Popen(['Xvfb', '-displayfd', str(w), '-noreset', '-screen', '0', '1280x1024x24', '-nolisten', 'tcp'],
                         pass_fds=[w], stdout=subprocess.DEVNULL, stderr=open(tmp_path / 'xvfb.log', 'w'))
    os.close(w)
    # Xvfb writes the number and its newline in two writes, and dies if the second finds the pipe
    # closed: read to the newline (or to the end, if it died first) before closing
    said = b''
    while not said.endswith(b'\n'):
        part = os.read(r, 32)
        if not part:
            break
        said += part
    os.close(r)
    number = said.decode().strip()
    if not number:
        x.kill()
        pytest.fail('Xvfb did not start')
    return x, ':' + number


def test_lcm_logplayer_plays_the_run_into_lcm_spy(demo, tmp_path, lcm_url):
    """lcm-spy (Debian's, started as script/auv-spy starts it, on the project's type jar)
    under a virtual X server, on a bus lcm-logplayer plays the demo run onto at half its
    recorded pace: lcm-spy says it found every one of our types, its socket is on the bus's port, and
    its window's table (read from the table, and each row seen drawn in a screenshot from
    the X server) has a row for every channel of the run, decoded with our types, with the
    run's count of messages."""
    jar = BUILD / 'share' / 'auv-lcmtypes.jar'
    assert jar.exists(), '%s is missing (make)' % jar
    classes = tmp_path / 'classes'
    subprocess.run(['javac', '-cp', '/usr/share/java/lcm.jar', '-d', str(classes),
                    str(ROOT / 'test' / 'py' / 'spy' / 'SpyTable.java')], check=True)
    recorded, types = {}, {}
    for e in lcm.EventLog(str(demo / 'mission.lcmlog'), 'r'):
        recorded[e.channel] = recorded.get(e.channel, 0) + 1
        if e.channel not in types and not e.channel.startswith('LCM_'):
            types[e.channel] = type(auvtools.decode(e.data, channel=e.channel)).__name__
    ours = {ch: n for ch, n in recorded.items() if not ch.startswith('LCM_')}  # LCM_SELF_TEST: lcm-logger's
    assert {'STATE', 'THRUST', 'FRAME_DOWN', 'SIM_FRAME_DOWN', 'TICK'} <= set(ours), sorted(recorded)
    x, display = start_xvfb(tmp_path)
    shot = tmp_path / 'lcm-spy.png'
    cp = ':'.join(['/usr/share/java/lcm.jar', '/usr/share/java/jchart2d.jar', str(jar), str(classes)])
    spy = subprocess.Popen(['java', '-cp', cp, 'SpyTable', str(shot), '--lcm-url=' + lcm_url],
                           env=dict(os.environ, DISPLAY=display), stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        said = []
        for line in spy.stdout:
            said.append(line.strip())
            if line.strip() == 'started':
                break
        n_types = len(list((ROOT / 'lcmtypes').glob('*.lcm')))
        if spy.poll() is not None or 'started' not in said:
            pytest.fail('lcm-spy ended at its start (exit %s, X %s %s: %s): %s\n%s' % (
                spy.wait(), display, x.poll(), (tmp_path / 'xvfb.log').read_text(), said, spy.stderr.read()[:600]))
        assert 'Found %d LCM types' % n_types in said, said
        port = int(re.search(r':(\d+)', lcm_url).group(1))
        deadline = time.time() + 60
        while port not in udp_ports_of(spy.pid) and time.time() < deadline:
            time.sleep(0.2)
        assert port in udp_ports_of(spy.pid), 'lcm-spy has no socket on port %d' % port
        # At half the recorded pace: lcm-spy's socket has the system's default receive buffer (LCM's
        # Java URL has no option for it), which a loaded machine overruns at full pace now and then
        player = subprocess.run(['lcm-logplayer', '-s', '0.5', '-l', lcm_url, str(demo / 'mission.lcmlog')],
                                capture_output=True, text=True, timeout=300)
        assert player.returncode == 0, player.stderr
        time.sleep(1.0)
        out, err = spy.communicate('read\n', timeout=60)
    finally:
        if spy.poll() is None:
            spy.kill()
            spy.wait()
        x.terminate()
        x.wait()
    lines = [line.split('\t') for line in out.splitlines()]
    assert ['title', 'LCM Spy'] in lines, out + err
    columns = next(cols[1:] for cols in lines if cols[0] == 'columns')
    rows = {cols[1]: dict(zip(columns + ['inked'], cols[1:])) for cols in lines if cols[0] == 'row'}
    assert shot.stat().st_size > 0
    for ch, n in ours.items():
        row = rows.get(ch)
        assert row, 'no row for %s in lcm-spy: %s' % (ch, sorted(rows))
        assert row['Type'] == types[ch] and row['Undecodable'] == '0', (ch, row)
        # Every message heard (a datagram lost on a loaded machine is allowed for, not a whole channel).
        assert 0.95 * n <= int(row['Num Msgs']) <= n, (ch, n, row)
        assert int(row['inked'].split('=')[1]) > 100, 'the row of %s is not drawn in %s' % (ch, shot)


def test_a_restarted_process_replays_each_start(tmp_path, lcm_url):
    """The propulsion stopped mid-mission (SIGTERM) and restarted by the supervisor: its
    journal holds two starts, each replayed alone and identical to what it published."""
    sys.path.insert(0, str(ROOT / 'test' / 'py'))
    from runkit import processes_of, run_demo, component_name, wait_for_component

    def during(p, run_dir):
        victim = wait_for_component(run_dir, 'propulsion')
        time.sleep(2.0)
        os.kill(victim, signal.SIGTERM)
        deadline = time.time() + 10
        while time.time() < deadline and not any(component_name(c) == 'propulsion' and pid != victim
                                                   for pid, c in processes_of(run_dir)):
            time.sleep(0.05)

    code, out, run_dir = run_demo(tmp_path, lcm_url, during)
    assert 'restarts    propulsion 1' in out, out
    log = run_dir / 'mission.lcmlog'
    for instance in (1, 2):
        p = replay(log, '--proc', 'propulsion', '--instance', instance)
        assert p.returncode == 0, p.stdout + p.stderr
        assert 'was started 2 times' in p.stdout
        m = re.search(r'^identical \((\d+) outputs', p.stdout, re.M)
        assert m and int(m.group(1)) > 10, p.stdout
    p = replay(log, '--proc', 'propulsion', '--instance', 3)
    assert p.returncode == 2 and '--instance 1..2' in p.stderr


# A changed setting of each process, and an output field it must move.
WHAT_IF = {
    'dvl': ('dvl.zero_heading=0.1', 'STATE', 'heading'),
    'altimeter': ('altimeter.window=5', 'ALTIMETER', 'altitude'),
    'acoustics': ('acoustics.speed_of_sound=1400', 'PING', 'bearing'),
    'dac': ('dac.ai_volts_per_count=0.0011', 'DAC_IN', 'volts[13]'),
    'down': ('downcam.offset=[0.3, 0, 0]', 'FRAME_DOWN', 'detections[0].position_vehicle[0]'),
}


@pytest.mark.parametrize('proc', sorted(WHAT_IF))
def test_each_process_reports_a_changed_setting_as_a_divergence(demo, proc):
    setting, channel, field = WHAT_IF[proc]
    p = replay(demo / 'mission.lcmlog', '--proc', proc, '--set', setting)
    assert p.returncode == 1, p.stdout + p.stderr
    m = re.search(r'^%s\s+%s\s+(\d+)\s+([\d.e+-]+)\s+([-\d.]+)\s+([-\d.]+)$' % (channel, re.escape(field)),
                  p.stdout, re.M)
    assert m, p.stdout
    n, largest, first, last = int(m.group(1)), float(m.group(2)), float(m.group(3)), float(m.group(4))
    assert n > 0 and largest > 0 and first <= last


def test_the_behavior_replays_from_the_log_alone(demo):
    """Without its journal the behavior still replays: its ticks in the log decide."""
    p = replay(demo / 'mission.lcmlog', '--from-log')
    assert p.returncode == 0 and re.match(r'identical \(\d+ decisions\)', p.stdout), p.stdout + p.stderr
