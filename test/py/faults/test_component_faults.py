"""Faults the federation must survive on the simulated demo mission (make test-faults):
every component killed in turn, garbage on every channel. In each, the others keep
running, the killed one is back within 1 s, the mission completes, and the thrusters are
at zero whenever the vehicle's state is unknown."""
import os
import random
import signal
import time

import lcm
import auv
import auvtools
from runkit import (assert_log_complete, assert_scored, assert_thrusters_zero_when_state_unknown, component_name,
                    processes_of, read_log, run_demo)

# channel -> the process that publishes it (for "no gap on the channels of the processes not killed")
PUBLISHERS = {'STATE': 'dvl', 'DVL': 'dvl', 'DEPTH': 'depth', 'ALTIMETER': 'altimeter', 'THRUST': 'propulsion',
              'DAC_IN': 'dac', 'TICK': 'behavior', 'SIM_TRUTH': 'sim'}
PERIODIC = ('DEPTH', 'ALTIMETER', 'THRUST', 'DAC_IN', 'TICK', 'SIM_TRUTH')


def worst_gaps(msgs, start_us, end_us):
    """The longest silence of each periodic channel in the log between two wall times,
    from the log's own receive timestamps (what the LCM log shows)."""
    last, worst = {}, {}
    for ch, ts, _, _ in msgs:
        if ch not in PERIODIC or not (start_us <= ts <= end_us):
            continue
        if ch in last:
            worst[ch] = max(worst.get(ch, 0), ts - last[ch])
        last[ch] = ts
    return worst


def test_each_component_killed_in_turn(tmp_path, lcm_url):
    kills = []  # (name, utime of the kill in clock time, seconds until it was back)
    fifo = {}  # component -> it runs in SCHED_FIFO (realtime.<key>, as root)

    def killer(p, run_dir):
        deadline = time.time() + 30
        while time.time() < deadline and len(processes_of(run_dir)) < 10:
            time.sleep(0.1)
        time.sleep(1.0)
        for pid, cmd in processes_of(run_dir):
            try:
                fifo[component_name(cmd)] = os.sched_getscheduler(pid) == os.SCHED_FIFO
            except OSError:
                pass
        # First the state goes unknown for a while: the dvl hangs (SIGSTOP) until the
        # supervisor sees its heartbeat stop and replaces it.
        stopped = [pid for pid, cmd in processes_of(run_dir) if component_name(cmd) == 'dvl']
        if stopped:
            os.kill(stopped[0], signal.SIGSTOP)
            while p.poll() is None and any(q == stopped[0] for q, _ in processes_of(run_dir)):
                time.sleep(0.05)
            time.sleep(1.0)
        order = ['dvl', 'depth', 'altimeter', 'acoustics', 'propulsion', 'dac', 'camera-front', 'camera-down']
        for name in order:
            if p.poll() is not None:
                return
            victims = [(pid, cmd) for pid, cmd in processes_of(run_dir) if component_name(cmd) == name]
            if not victims:
                continue
            pid = victims[0][0]
            t0 = time.time()
            os.kill(pid, signal.SIGKILL)
            back = None
            while time.time() - t0 < 3 and back is None:
                if any(component_name(c) == name and q != pid for q, c in processes_of(run_dir)):
                    back = time.time() - t0
                time.sleep(0.005)
            kills.append((name, int(t0 * 1e6), back))
            time.sleep(1.0)

    code, out, run_dir = run_demo(tmp_path, lcm_url, killer)
    assert code == 0, out
    assert len(kills) >= 6, kills
    assert 'altimeter' in fifo and 'dvl' in fifo, fifo
    assert 'stopped heartbeating: killing it' in out
    for name, _, back in kills:
        assert back is not None and back < 1.0, (name, back, out)
        assert '%s exited with status -9' % name in out
    msgs = read_log(run_dir / 'mission.lcmlog')
    assert_log_complete(run_dir / 'mission.lcmlog')
    assert assert_thrusters_zero_when_state_unknown(msgs) >= 1  # killing dvl leaves the state unknown
    # Around each kill, the channels of the processes that were not killed have no gap over
    # 200 ms, or none longer than the same channel has anyway away from every kill: a loaded
    # machine makes gaps of its own (the log's receive times are wall time), and what is
    # judged here is that a kill makes none. A publisher in the ordinary class (the altimeter
    # and the behavior always, every process for an ordinary user) shares a core with whatever
    # else is busy there: beside two CPU hogs it waited up to 150 ms away from the kills and
    # 290 ms near one (a restarted process starts in SCHED_FIFO), so for it the judgement is
    # that it kept going: no gap of half a second, or 1.5 times its own away from the kills.
    windows = [(t - 500_000, t + 1_500_000) for _, t, _ in kills]
    first, last = msgs[0][1], msgs[-1][1]
    calm = {}
    edges = [first] + [x for w in sorted(windows) for x in w] + [last]
    for a, b in zip(edges[::2], edges[1::2]):
        for ch, gap in worst_gaps(msgs, a, b).items():
            calm[ch] = max(calm.get(ch, 0), gap)
    for name, t_kill, _ in kills:
        for ch, gap in worst_gaps(msgs, t_kill - 500_000, t_kill + 1_500_000).items():
            if PUBLISHERS[ch] != name:
                allowed = max(200_000 if fifo.get(PUBLISHERS[ch]) else 500_000, 1.5 * calm.get(ch, 0))
                assert gap < allowed, 'killing %s: %s had a gap of %.0f ms (%.0f ms away from the kills)' % (
                    name, ch, gap / 1000, calm.get(ch, 0) / 1000)
    assert 'DropOnBin[90]                  done: dropped on a bin' in out
    assert_scored(out)


def test_garbage_on_every_channel(tmp_path, lcm_url):
    channels = ['STATE', 'DVL', 'DEPTH', 'ALTIMETER', 'PING', 'THRUST', 'DAC_IN', 'WAYPOINT', 'CAMERA_CMD', 'DROPPER',
                'TICK', 'FRAME_FRONT', 'FRAME_DOWN', 'SIM_FRAME_FRONT', 'SIM_FRAME_DOWN', 'HEARTBEAT', 'ERROR',
                'BEHAVIOR_EVENT', 'SIM_TRUTH', 'SIM_FAULT']
    fingerprints = {}
    for name in dir(auv):
        t = getattr(auv, name)
        if hasattr(t, '_get_packed_fingerprint'):
            fingerprints[name] = t._get_packed_fingerprint()
    rng = random.Random(7)

    def spammer(p, run_dir):
        main, frames = lcm.LCM(lcm_url), lcm.LCM(auvtools.frames_url(lcm_url))
        n = 0
        while p.poll() is None and n < 20000:
            ch = rng.choice(channels)
            kind = rng.random()
            if kind < 0.4:
                data = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 300)))
            else:
                # a real fingerprint with a truncated or random body: reaches the decoder
                fp = rng.choice(list(fingerprints.values()))
                data = fp + bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 64)))
            (frames if ch.startswith(('FRAME_', 'SIM_FRAME_')) else main).publish(ch, data)
            n += 1
            time.sleep(0.002)

    code, out, run_dir = run_demo(tmp_path, lcm_url, spammer)
    assert code == 0, out
    assert 'restarts    none' in out, out
    assert_log_complete(run_dir / 'mission.lcmlog')
    assert 'DropOnBin[90]                  done: dropped on a bin' in out
    assert_scored(out)
