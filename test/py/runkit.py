"""What tests of whole runs share: the demo mission run under the supervisor, the
processes a run started (found by their command lines: every component gets --config
inside the run's directory), and checks of a run's LCM log and summary."""
import os
import re
import subprocess
import sys
import threading

import lcm

import auv

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
WARP = 5


def processes_of(run_dir):
    """[(pid, argv)] of the processes whose command line names run_dir or which run in it
    (the simulator is given the configuration itself), auv-run itself excepted."""
    out = []
    run_dir = os.path.realpath(str(run_dir))
    for d in os.listdir('/proc'):
        if not d.isdigit():
            continue
        try:
            cmd = [c.decode(errors='replace') for c in open('/proc/%s/cmdline' % d, 'rb').read().split(b'\0') if c]
            cwd = os.readlink('/proc/%s/cwd' % d)
        except OSError:
            continue
        if cmd and (cwd == run_dir or any(run_dir in c for c in cmd)) and not any('auv-run' in c for c in cmd):
            out.append((int(d), cmd))
    return out


def component_name(cmd):
    """The supervisor's name for a component from its argv: dvl, camera-front, ..."""
    exe = os.path.basename(cmd[0])
    if exe == 'auv-camera' and '--name' in cmd:
        return 'camera-' + cmd[cmd.index('--name') + 1]
    if exe == 'lcm-logger' and any(a.endswith('.frames.lcmlog.fifo') for a in cmd):
        return 'lcm-logger-frames'  # the camera frames' group's logger
    return exe[4:] if exe.startswith('auv-') else exe


def cpu_seconds(pid):
    """User + system CPU time of a process so far, seconds (/proc/PID/stat)."""
    with open('/proc/%d/stat' % pid) as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def numbered_gaps(path, channel='TICK', decode=None, max_skew_s=None):
    """The behavior numbers its ticks and its events: (count, [(a, b)] where b != a + 1) of
    channel's messages in the log, in the order logged. Garbage published by a test is
    skipped: what does not decode, or (max_skew_s) carries a time far from when it was logged."""
    decode = decode or auv.tick_t.decode
    seqs = []
    for e in lcm.EventLog(str(path), 'r'):
        if e.channel != channel:
            continue
        try:
            m = decode(e.data)
        except Exception:  # ValueError, struct.error, ...
            continue
        if max_skew_s is None or abs(m.utime - e.timestamp) < max_skew_s * 1e6:
            seqs.append(m.sequence)
    return len(seqs), [(a, b) for a, b in zip(seqs, seqs[1:]) if b != a + 1]


def assert_log_complete(path):
    """The behavior's ticks are numbered: every one of them is in the log."""
    # A random body that happens to decode has a time nowhere near the run's.
    n, missing = numbered_gaps(path, max_skew_s=3600)
    assert n and not missing, 'ticks missing from the log: %s' % missing[:5]


def run_demo(tmp_path, lcm_url, during):
    """The demo mission under script/auv-run at WARP, its logs in tmp_path/fault, with
    during(popen, run_dir) running on a thread meanwhile. (exit status, output, run_dir)."""
    cmd = [sys.executable, os.path.join(ROOT, 'script', 'auv-run'), '--config', os.path.join(ROOT, 'config', 'sim.conf'),
           '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--warp', str(WARP), '--run', 'fault',
           '--logs', str(tmp_path), '--lcm-url', lcm_url, '--no-plot']
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    run_dir = tmp_path / 'fault'
    t = threading.Thread(target=during, args=(p, run_dir), daemon=True)
    t.start()
    out, _ = p.communicate(timeout=600)
    t.join(5)
    return p.returncode, out, run_dir


def read_log(path):
    """(channel, receive time in the log (wall, us), message utime (clock, us), decoded or None)."""
    types = {'STATE': auv.vehicle_state_t, 'THRUST': auv.thrust_t, 'SIM_TRUTH': auv.sim_truth_t,
             'ERROR': auv.log_entry_t}
    msgs = []
    for e in lcm.EventLog(str(path), 'r'):
        t = types.get(e.channel)
        # every project message starts with its int64 utime, after the 8-byte fingerprint
        utime = int.from_bytes(e.data[8:16], 'big', signed=True) if len(e.data) >= 16 else None
        try:
            m = t.decode(e.data) if t else None
        except Exception:
            m = None
        msgs.append((e.channel, e.timestamp, utime, m))
    return msgs


def state_known(s):
    """What the control needs of a state: where the vehicle is, its heading and its depth."""
    return s.position_valid and s.heading_valid and s.depth_valid


def assert_thrusters_zero_when_state_unknown(msgs, slack_s=0.25, stale_s=0.5):
    """The state is unknown stale_s after the last STATE, or from a STATE that says it is
    not valid (state_known); by slack_s later the thrust the simulator applies (what the
    DAC outputs really drive) is zero, and stays zero until the next valid STATE. Clock
    time throughout. Returns how many spells of unknown state it checked."""
    states = [m for ch, _, _, m in msgs if ch == 'STATE' and m is not None]
    applied = [(m.utime, m.thrust) for ch, _, _, m in msgs if ch == 'SIM_TRUTH' and m is not None]
    spells = []  # (unknown from, known again at)
    invalid_since = None
    for a, b in zip(states, states[1:]):
        if not state_known(a) and invalid_since is None:
            invalid_since = a.utime
        if state_known(b) and invalid_since is not None:
            spells.append((invalid_since + slack_s * 1e6, b.utime))
            invalid_since = None
        if b.utime > a.utime + (stale_s + slack_s) * 1e6:
            spells.append((a.utime + (stale_s + slack_s) * 1e6, b.utime))
    for unknown_from, known_at in spells:
        if known_at <= unknown_from:
            continue
        late = [(u, th) for u, th in applied if unknown_from <= u < known_at]
        assert late, 'no truth between %d and %d' % (unknown_from, known_at)
        bad = [(u, th) for u, th in late if any(abs(f) > 1e-3 for f in th)]  # 0 V is 1e-8 N in the model
        assert not bad, 'thrust %s applied %.3f s after the state became unknown' % (
            list(bad[0][1]), (bad[0][0] - unknown_from) * 1e-6 + slack_s)
    return len([1 for f, k in spells if k > f])


def errors_about(msgs, word):
    """The ERROR entries (warnings and errors) whose place or message names word."""
    return [m for ch, _, _, m in msgs if ch == 'ERROR' and m is not None and (word in m.where or word in m.message)]


def assert_scored(out):
    """The demo mission's outcome: the marker on a bin, surfaced above the pinger."""
    m = re.search(r'marker 1 landed at \[[-\d.]+, [-\d.]+\]: ([\d.]+) m from the nearest bin centre', out)
    assert m and float(m.group(1)) < 0.3, out
    m = re.search(r'score       ([\d.]+) m from the pinger', out)
    assert m and float(m.group(1)) < 1.5, out


def stop_process(proc, grace=10):
    """SIGTERM, then SIGKILL after grace seconds; the exit status."""
    import signal
    import subprocess
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def wait_for_component(run_dir, name, timeout=20):
    """The pid of the run's component called name (component_name), once it runs; None after timeout."""
    import time
    deadline = time.time() + timeout
    while time.time() < deadline:
        for pid, cmd in processes_of(run_dir):
            if component_name(cmd) == name:
                return pid
        time.sleep(0.2)
    return None
