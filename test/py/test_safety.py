"""The kill switch, the mission switch's countdown, the leak sensor and the battery, on the
simulator through the whole system (auv-run, the demo mission): what the simulator applies
to the thrusters (SIM_TRUTH.thrust, simulated time) and how the mission ends. The figures
(kill to zero thrust, leak to the surface) are printed in mission time (pytest -s shows them)."""
import math
import os
import subprocess
import sys

import auv
import lcm

from runkit import ROOT, WARP

SURFACE = 0.15  # behavior.abort_surface_depth: the mission's own "at the surface"


def run(tmp_path, lcm_url, name, sets, mission='demo.auv', time_limit=None, config='sim.conf'):
    """auv-run on the test's own LCM bus (lcm_url), so that a suite running beside it (another
    user's, or make run's on the default bus) is never heard."""
    cmd = [sys.executable, os.path.join(ROOT, 'script', 'auv-run'), '--config', os.path.join(ROOT, 'config', config),
           '--mission', os.path.join(ROOT, 'script', 'missions', mission) if '/' not in mission else mission,
           '--warp', str(WARP), '--run', name, '--logs', str(tmp_path), '--lcm-url', lcm_url, '--no-plot']
    for s in sets:
        cmd += ['--set', s]
    if time_limit:
        cmd += ['--time-limit', str(time_limit)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    return p.returncode, p.stdout + p.stderr, tmp_path / name


def truth_and_arming(run_dir):
    """SIM_TRUTH (sim_time, thrust, depth) and ARMING (utime, state) from the run's log."""
    truth, arming = [], []
    for e in lcm.EventLog(str(run_dir / 'mission.lcmlog'), 'r'):
        if e.channel == 'SIM_TRUTH':
            m = auv.sim_truth_t.decode(e.data)
            truth.append((m.sim_time, list(m.thrust), -m.position[2], m.utime))
        elif e.channel == 'ARMING':
            m = auv.arming_t.decode(e.data)
            arming.append((m.utime, m.state, m.reason))
    return truth, arming


def still(thrust):
    return all(abs(f) < 1e-3 for f in thrust)  # 0 V is 1e-8 N in the thrust model


def zero_after(truth, t):
    """Simulated seconds from t until the applied thrust is zero and stays zero to the end."""
    last_moving = max((st for st, th, _, _ in truth if st >= t and not still(th)), default=t)
    return last_moving - t


def events(run_dir):
    return (run_dir / 'events.log').read_text()


def test_kill_mid_mission_zeroes_the_thrusters_and_ends_the_mission(tmp_path, lcm_url):
    kill_mid_mission(tmp_path, lcm_url, [])


def kill_mid_mission(tmp_path, lcm_url, extra_sets):
    # The mission switch at 20 s of simulated time starts the mission after the start-up
    # (which a loaded machine makes long); the kill comes 20 s into it.
    kill_at = 40.0
    code, out, run_dir = run(tmp_path, lcm_url, 'kill',
                             ['sim.mission_switch_at=20', 'sim.kill_at=%g' % kill_at] + extra_sets)
    assert code == 4, out  # MISSION_KILLED
    truth, arming = truth_and_arming(run_dir)
    before = [th for st, th, _, _ in truth if kill_at - 3 <= st < kill_at]
    assert any(not still(th) for th in before), 'the thrusters were not driven before the kill: the test shows nothing'
    delay = zero_after(truth, kill_at)
    print('kill to zero applied thrust: %.3f s of mission time' % delay)
    assert delay <= 0.1, delay
    assert [s for _, s, _ in arming].count(auv.arming_t.KILLED) > 0
    ev = events(run_dir)
    assert ev.index('demo.auv: main()') < ev.index('running -> killed'), 'the kill came before the mission started'
    assert 'running -> killed: kill switch pulled' in ev
    assert 'mission ended: killed: kill switch pulled' in ev
    assert 'dac: kill switch pulled (DI0): every output held at 0 V' in ev
    assert 'killed' in out.split('== mission summary')[1]


def test_kill_in_the_hard_pool_the_thrusters_spin_down_over_their_lag(tmp_path, lcm_url):
    """config/sim-hard.conf: sim.thruster_tau = 0.15. The outputs go to 0 V as fast as in the
    kind pool; what the water gets decays with the thrusters' own lag, e^(-t/tau)."""
    # restart_on_rearm keeps the mission (and so the log) going after the kill, for the
    # spin-down to be seen whole; the run ends at its time limit.
    kill_at = 40.0
    code, out, run_dir = run(tmp_path, lcm_url, 'hardkill',
                             ['sim.mission_switch_at=20', 'sim.kill_at=%g' % kill_at, 'safety.restart_on_rearm=1'],
                             config='sim-hard.conf', time_limit=45)
    assert code == 124, out
    truth, _ = truth_and_arming(run_dir)
    peak = max(max(abs(f) for f in th) for st, th, _, _ in truth if kill_at - 1 <= st < kill_at)
    assert peak > 2, 'the thrusters were hardly driven before the kill: the test shows nothing'

    def below(newtons):
        return next(st for st, th, _, _ in truth if st >= kill_at and all(abs(f) < newtons for f in th)) - kill_at
    figures = {n: below(n) for n in (1.0, 0.1)}
    print('hard pool, kill to applied thrust below 1 N: %.2f s, below 0.1 N: %.2f s, zero: %.2f s (from %.1f N)' % (
        figures[1.0], figures[0.1], zero_after(truth, kill_at), peak))
    # The 0 V command within 0.1 s, then the lag: tau ln(peak / 1 N), with a step's slack.
    tau = 0.15
    assert figures[1.0] <= 0.1 + tau * math.log(peak / 1.0) + 0.05, figures


def test_kill_released_and_rearmed_restarts_the_mission(tmp_path, lcm_url):
    kill_at, release_at = 35.0, 39.0
    code, out, run_dir = run(tmp_path, lcm_url, 'rearm', ['sim.mission_switch_at=20', 'sim.kill_at=%g' % kill_at,
                                                  'sim.kill_release_at=%g' % release_at, 'safety.restart_on_rearm=1'])
    assert code == 0, out
    truth, _ = truth_and_arming(run_dir)
    held = [(st, th) for st, th, _, _ in truth if kill_at + 0.1 <= st < release_at]
    assert held and all(still(th) for _, th in held), 'thrust while the kill switch was pulled'
    ev = events(run_dir)
    assert ev.index('demo.auv: main()') < ev.index('running -> killed'), 'the kill came before the mission started'
    assert ev.count('demo.auv: main()') == 2, ev  # the mission ran from its start twice
    assert 'killed -> armed: re-armed after the kill: the mission restarts from the start' in ev
    assert 'DropOnBin[90]' in out and 'mission complete' in out


def test_leak_aborts_and_surfaces(tmp_path, lcm_url):
    leak_at = 30.0
    code, out, run_dir = run(tmp_path, lcm_url, 'leak', ['sim.leak_at=%g' % leak_at])
    assert code == 3, out  # aborted
    truth, _ = truth_and_arming(run_dir)
    assert any(d > 0.5 for st, _, d, _ in truth if leak_at - 1 <= st < leak_at), 'not under water at the leak'
    up = next((st for st, _, d, _ in truth if st >= leak_at and d < SURFACE), None)
    assert up is not None, 'never surfaced after the leak'
    print('leak to depth < %.2f m: %.1f s of mission time' % (SURFACE, up - leak_at))
    ev = events(run_dir)
    assert 'running -> aborted: leak: surfacing' in ev
    assert 'mission ended: leak: at the surface' in ev
    assert 'aborted' in out.split('== mission summary')[1]


def test_countdown_holds_the_thrusters_then_battery_warns_and_surfaces(tmp_path, lcm_url):
    # 15 V draining 0.05 V/s: below 14.4 V (warn) at 12 s, below 13.6 V (surface) at 28 s.
    code, out, run_dir = run(tmp_path, lcm_url, 'battery', ['safety.countdown=5', 'sim.battery_start=15',
                                                    'sim.battery_drain=0.05'])
    assert code == 3, out
    truth, arming = truth_and_arming(run_dir)
    countdown = next(u for u, s, _ in arming if s == auv.arming_t.COUNTDOWN)
    running = next(u for u, s, _ in arming if s == auv.arming_t.RUNNING)
    assert abs((running - countdown) * 1e-6 - 5) < 0.15, (running - countdown)
    during = [th for _, th, _, u in truth if countdown <= u < running]
    assert during and all(still(th) for th in during), 'thrust during the countdown'
    # The behavior starts once every component is up, which may be after running.
    assert any(not still(th) for _, th, _, u in truth if u >= running), 'no thrust once running'
    ev = events(run_dir)
    warn = ev.index('below the warning level 14.40 V')
    abort = ev.index('running -> aborted: battery')
    assert warn < abort
    assert 'below the surfacing level 13.60 V: surfacing' in ev
    assert 'at the surface' in ev


STATUS_MISSION = '''
# Reads the vehicle's status as behaviors see it: the arming state, the dropper, the devices.
behavior Status {
  real start;
  real dropped = 0;
  method onEnter(robot, t) {
    start = t;
    print("arming " + armingState() + ": " + armingReason());
    if (markersLeft() == null) print("markers before unknown");
  }
  method onThink(robot, t) {
    if (dropped == 0 && t - start > 1) { drop(); dropped = t; }
    if (dropped > 0 && t - dropped > 2) {
      print("markers after " + markersLeft() + ", last drop [" + lastDrop() + "]");
      print("health dvl " + deviceHealth("dvl") + ", dac " + deviceHealth("dac") + " (" + deviceStatus("dac") +
            "), nosuch " + deviceHealth("nosuch"));
      leave();
    }
  }
  method toString() { return "Status"; }
}
main() { queueBehavior(new Status()); }
'''


def test_behaviors_read_the_arming_state_the_dropper_and_the_devices_health(tmp_path, lcm_url):
    mission = tmp_path / 'status.auv'
    mission.write_text(STATUS_MISSION)
    code, out, run_dir = run(tmp_path, lcm_url, 'status', [], mission=str(mission))
    assert code == 0, out
    printed = (run_dir / 'behavior.log').read_text()
    assert 'arming running: countdown of 0 s over: the mission runs' in printed
    assert 'markers before unknown' in printed  # no DROPPER_STATUS since the behavior started
    assert 'markers after 1, last drop [accepted]' in printed  # dropper.markers = 2
    assert 'health dvl ok, dac ok (ok), nosuch unknown' in printed
