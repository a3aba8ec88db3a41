"""The log directory's disk full, mid-mission (a small filesystem made for the test):
no process dies, each reports the error once, and logging resumes when space returns.
The filesystem is a tmpfs mounted in a mount namespace of the test's own (userns.py), so
the test needs no root; the mission runs inside that namespace and so do the checks."""
import bisect
import os
import shutil
import subprocess
import sys
import threading
import time

from runkit import assert_log_complete
from userns import in_namespaces

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def test_disk_full_mid_mission(tmp_path, lcm_url):
    in_namespaces(mission_on_a_small_disk, tmp_path, lcm_url, mount=True)


def mission_on_a_small_disk(tmp_path, lcm_url):
    """In the test's own mount namespace: a 96 MB tmpfs (gone with the namespace)."""
    small_fs = tmp_path / 'small'
    small_fs.mkdir()
    p = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=96m', 'tmpfs', str(small_fs)], capture_output=True,
                       text=True)
    assert p.returncode == 0, 'cannot mount a tmpfs in the test\'s mount namespace: %s' % p.stderr.strip()
    filler = small_fs / 'filler'
    events = {}

    def fill(p):
        # The mission is under way: the behavior has written state lines for a few seconds of
        # mission time (waiting on the run, not on the wall clock, which a loaded machine stretches).
        state = small_fs / 'full' / 'state.log'
        end = time.monotonic() + 300
        while time.monotonic() < end and p.poll() is None:
            if state.exists() and len(state.read_text().splitlines()) >= 30:
                break
            time.sleep(0.1)
        with open(filler, 'wb') as f:
            try:
                while True:
                    f.write(b'\0' * (1 << 20))
                    f.flush()
            except OSError:
                pass
        events['full'] = time.time()
        time.sleep(3.0)
        os.unlink(filler)
        events['free'] = time.time()

    cmd = [sys.executable, os.path.join(ROOT, 'script', 'auv-run'), '--config', os.path.join(ROOT, 'config', 'sim.conf'),
           '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--warp', '5', '--run', 'full',
           '--logs', str(small_fs), '--lcm-url', lcm_url, '--no-plot']
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    t = threading.Thread(target=fill, args=(p,), daemon=True)
    t.start()
    out, _ = p.communicate(timeout=600)
    t.join(10)
    assert 'full' in events and 'free' in events, 'the mission ended before the disk was filled'
    assert p.returncode == 0, out
    assert 'restarts    none' in out, out
    run = small_fs / 'full'
    try:
        assert_nothing_lost(run)
    except AssertionError as e:
        # The small disk goes with the namespace: keep the run where the test's folder lasts.
        kept = tmp_path / 'full-kept'
        shutil.copytree(run, kept, dirs_exist_ok=True)
        raise AssertionError('%s (the run is kept in %s)' % (e, kept)) from None


def assert_nothing_lost(run):
    """The run went through the full spell: each process said so once a log file, and the
    LCM log and the behavior's state log lost nothing."""
    # Each process said it once per log file at most (its own, errors, events, state) on
    # the ERROR channel, which reached the LCM log through the full spell.
    import lcm
    import auv
    log = [(e.channel, e.data) for e in lcm.EventLog(str(run / 'mission.lcmlog'), 'r')]
    said, writer_said = {}, 0
    for channel, data in log:
        if channel == 'ERROR':
            m = auv.log_entry_t.decode(data)
            if 'keeping lines in memory until it can be written' in m.message:
                said[m.process] = said.get(m.process, 0) + 1
            writer_said += m.process == 'logwriter' and 'keeping the log in memory' in m.message
    # The behavior writes its state log ten times a second, so it meets the full disk for sure.
    assert said.get('behavior', 0) >= 1, said
    assert all(n <= 4 for n in said.values()), said
    assert writer_said == 1
    # The LCM log went through the full spell whole: the logger did not stop, and every
    # tick of the behavior is in it.
    assert_log_complete(run / 'mission.lcmlog')
    # Nothing was lost: the behavior's state log has its line for every tick the LCM log holds,
    # across the full spell (each line names its tick by the mission time it carries).
    lines = (run / 'state.log').read_text().splitlines()
    logged = sorted(float(l.split(' t ')[1].split()[0]) for l in lines if ' t ' in l)
    ticks = [auv.tick_t.decode(data).utime for channel, data in log if channel == 'TICK']
    # The mission's time starts at the tick main() ran on (after the arming state said running).
    started = next(ev.utime for ev in (auv.behavior_event_t.decode(data) for channel, data in log
                                       if channel == 'BEHAVIOR_EVENT') if ev.kind == 'mission_start')
    ticks = [u for u in ticks if u >= started]
    elapsed = [(u - ticks[0]) / 1e6 for u in ticks]
    elapsed = [t for t in elapsed if t <= logged[-1] + 0.001]  # the ticks after the mission's end write none
    assert len(elapsed) > 100

    def has_line(t):
        # The line prints its time to the millisecond, rounded by C from the process's own
        # arithmetic: a time on a half millisecond may round either way. Ticks are 100 ms apart.
        i = bisect.bisect_left(logged, t - 0.0011)
        return i < len(logged) and logged[i] <= t + 0.0011
    missing = [round(t, 4) for t in elapsed if not has_line(t)]
    assert not missing, 'ticks with no state line: %d of %d (%d lines), from %s' % (
        len(missing), len(elapsed), len(logged), missing[:10])
