"""The closed loop: auv-sim with the real dvl, depth, dac and propulsion processes on its
devices (pseudo-terminal, Modbus TCP), a waypoint request from this test, and the
outcome judged on SIM_TRUTH. At warp 1 and warp 10: the same mission, the same result.
Not warp 20: there the depth loop swung 0.2-0.4 m in 6 of 12 runs on a quiet machine
(December 2026), where it had held before. The cause is not established; the likely one is
the wall-clock cost of the DAC module's tick, two Modbus requests since the discrete inputs
(docs/protocols/dac.md), which at warp 20 makes the depth come too seldom in mission time.
The next day 24 runs of 24 at warp 20 reached and held (12 quiet, 12 beside two busy loops):
the swing comes and goes with the machine's hour, so warp 20 stays out."""
import math
import os
import subprocess
import threading
import time

import pytest

import auvtools  # on the path from conftest
from simrun import Sim, Truth, load_config, write_run_conf

TARGET = (5.0, 3.0, -1.5)
HEADING = math.pi / 2
PROCS = ['dvl', 'depth', 'dac', 'arming', 'propulsion']  # propulsion drives only while auv-arming says running
DEVICE_KEY = {'dac': 'dmm32'}  # the configuration's devices key of a process, where it differs
# Every noise of the simulator stays on, the DVL's dropouts included (lib/nav bridges a
# short dropout from the last locked sample, so it loses no distance).
SETS = [s for s in os.environ.get('SIM_SETS', '').split(';') if s]


class Clock:
    """The clock library's time for a run with this epoch and warp (lib/clock/clock.h)."""

    def __init__(self, warp):
        self.warp = warp
        self.epoch = int(time.time() * 1e6)

    def now(self):
        return int(self.epoch + (time.time() * 1e6 - self.epoch) * self.warp)


class Commander:
    """What a behavior would do: heartbeat as "test" and the waypoint request twice a clock
    second, until stopped. Twice, not once: propulsion's heartbeat_timeout (1.5 s) leaves a
    beat once a second only 0.5 clock seconds of slack (25 ms of wall time at warp 20, 50 ms
    at warp 10), which this thread (Python, in the ordinary class) missed beside two CPU hogs."""

    def __init__(self, url, clock):
        import lcm
        from auv import heartbeat_t, waypoint_t
        self.lc, self.clock = lcm.LCM(url), clock
        self.hb, self.wp = heartbeat_t(), waypoint_t()
        self.hb.name, self.hb.pid, self.hb.state, self.hb.status = 'test', os.getpid(), heartbeat_t.STATE_OK, 'ok'
        self.wp.mode = waypoint_t.MODE_WAYPOINT
        self.wp.position = list(TARGET)
        self.wp.heading = HEADING
        self.wp.depth = -TARGET[2]
        self.wp.source = 'test'
        self.wp.sequence = 1
        self.first_utime = None
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        period = 0.5 / self.clock.warp
        while not self._stop:
            now = self.clock.now()
            self.hb.utime = now
            self.lc.publish('HEARTBEAT', self.hb.encode())
            self.wp.utime = now
            self.lc.publish('WAYPOINT', self.wp.encode())
            if self.first_utime is None:
                self.first_utime = now
            time.sleep(period)

    def stop(self):
        self._stop = True
        self._thread.join(2)


def errors(t):
    d = math.dist(t.position, TARGET)
    h = abs((t.heading - HEADING + math.pi) % (2 * math.pi) - math.pi)
    return d, h


@pytest.mark.parametrize('warp', [10, 1])
def test_waypoint_reached_and_held_at_warp(warp, bin_path, run_dir, proc_env, lcm_url):
    for p in PROCS:
        bin_path(p)
    clock = Clock(warp)
    env = dict(proc_env, AUV_WARP=str(warp), AUV_EPOCH_US=str(clock.epoch))
    cfg = load_config()
    procs = []
    with Sim(bin_path('sim'), run_dir, env, sets=SETS) as sim:
        truth = Truth(lcm_url)
        run_conf = write_run_conf(run_dir)
        try:
            for p in PROCS:
                out = open(run_dir / ('%s.out' % p), 'wb')
                # As the supervisor starts them: the control path in SCHED_FIFO where it may.
                prio = auvtools.priority_setter(realtime=int(cfg.get('realtime.' + DEVICE_KEY.get(p, p), 0)),
                                                who='test')
                procs.append((p, subprocess.Popen([bin_path(p), '--config', str(run_conf)], env=env, stdout=out,
                                                  stderr=subprocess.STDOUT, preexec_fn=prio), out))
            # Let the estimate settle (the DVL starts pinging, depth arrives) before asking.
            time.sleep(2.0 / warp + 0.5)
            for name, p, _ in procs:
                assert p.poll() is None, '%s exited: %s' % (name, (run_dir / ('%s.out' % name)).read_text())
            cmd = Commander(lcm_url, clock)
            start = truth.wait(lambda m: cmd.first_utime is not None and m.utime >= cmd.first_utime, 5)
            assert start is not None
            # 40 s to reach, then 10 s of holding, and a margin: in simulated seconds.
            end = truth.wait(lambda m: m.sim_time > start.sim_time + 55, 55.0 / warp + 20)
            cmd.stop()
        finally:
            for name, p, out in procs:
                p.terminate()
            for name, p, out in procs:
                try:
                    p.wait(5)
                except subprocess.TimeoutExpired:
                    p.kill()
                out.close()
        msgs = [m for m in truth.all() if m.sim_time >= start.sim_time]
        truth.close()
    assert end is not None, 'the simulation stalled: %s' % sim.log()
    reached = next((m for m in msgs if errors(m)[0] < 0.2 and errors(m)[1] < math.radians(5)), None)
    last = msgs[-1]
    assert reached is not None, 'never reached: ended at %s heading %.3f' % (list(last.position), last.heading)
    took = reached.sim_time - start.sim_time
    assert took < 40, 'reached after %.1f s' % took
    # Held: some 10 s window that starts by 40 s in, within 0.1 m (and 5 degrees) throughout.
    held = None
    for i, m in enumerate(msgs):
        if m.sim_time < reached.sim_time or m.sim_time > start.sim_time + 40:
            continue
        window = [x for x in msgs[i:] if x.sim_time <= m.sim_time + 10]
        if window[-1].sim_time < m.sim_time + 9.9:
            break
        if all(errors(x)[0] < 0.1 and errors(x)[1] < math.radians(5) for x in window):
            held = m
            break
    worst = max(errors(x)[0] for x in msgs if x.sim_time > reached.sim_time)
    if os.environ.get('SIM_TRACE'):
        for m in msgs[::25]:
            print('%6.2f  pos %s  err %.3f m %.1f deg' % (m.sim_time - start.sim_time, ['%.3f' % v for v in m.position],
                                                           errors(m)[0], math.degrees(errors(m)[1])))
    assert held is not None, 'did not hold within 0.1 m for 10 s after reaching (worst %.3f m)' % worst
    print('warp %g: reached in %.1f s, holding from %.1f s' % (warp, took, held.sim_time - start.sim_time))
