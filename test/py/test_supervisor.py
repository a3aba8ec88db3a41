"""The supervisor on the simulator, at a high warp: a mission completes with
everything logged; a component killed mid-mission is restarted and the mission still
completes; a behavior that loops forever is stopped by its budget and the next one
runs; SIGTERM stops everything and leaves no process behind."""
import os
import signal
import subprocess
import sys
import time

import pytest

from runkit import component_name, processes_of, wait_for_component

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RUN = os.path.join(ROOT, 'script', 'auv-run')

MISSION = r'''
behavior Dive {
  method onEnter(robot, t) { holdDepth(1, 0); }
  method onThink(robot, t) { if (abs(robot.depth - 1) < 0.1) leave(); }
  method toString() { return "Dive"; }
}
behavior Spinner {
  method onThink(robot, t) { while (1) { } }
  method toString() { return "Spinner"; }
}
main() {
  missionTimeLimit(300);
  queueBehavior(new Dive());
  queueBehavior(new Spinner());
  queueBehavior(new GoTo([%(x)s, 1, -1], 0, 200));
  queueBehavior(new GoTo([0, 0, -1], PI, 200));
}
'''


def test_the_logger_keeps_a_burst_it_could_not_handle_at_once(tmp_path, lcm_url):
    """lcm-logger as the supervisor starts it (auvtools.logger_env) keeps every message of
    a burst that arrived while it was stopped; liblcm alone keeps 30 queued for its one
    subscription and drops the rest, which once lost TICKs from a mission's log at warp 20."""
    import lcm
    import auvtools  # on the path from conftest

    def logged(env, n=3000):
        log = tmp_path / 'burst.lcmlog'
        url = lcm_url + '&recv_buf_size=%d' % (64 << 20)
        p = subprocess.Popen(['lcm-logger', '-q', '-f', '--lcm-url=' + url, str(log)], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(0.5)
            lc = lcm.LCM(lcm_url)
            os.kill(p.pid, signal.SIGSTOP)
            for i in range(n):
                lc.publish('BURST', i.to_bytes(4, 'big') * 8)
            os.kill(p.pid, signal.SIGCONT)
            time.sleep(1.5)
        finally:
            os.kill(p.pid, signal.SIGCONT)
            p.send_signal(signal.SIGINT)
            p.wait(10)
        got = [int.from_bytes(e.data[:4], 'big') for e in lcm.EventLog(str(log), 'r') if e.channel == 'BURST']
        log.unlink()
        return got

    env = auvtools.logger_env(dict(os.environ))
    assert env is not None, 'the build has no auv-logger-queue.so'
    assert logged(env) == list(range(3000))
    plain = dict(os.environ)
    plain.pop('LD_PRELOAD', None)
    assert len(logged(plain)) < 3000  # what the preload is for


def start(tmp_path, lcm_url, x=3, warp=20, extra=()):
    m = tmp_path / 'mission.auv'
    m.write_text(MISSION % {'x': x})
    cmd = [sys.executable, RUN, '--config', os.path.join(ROOT, 'config', 'sim.conf'), '--mission', str(m),
           '--warp', str(warp), '--run', 'test', '--logs', str(tmp_path / 'logs'), '--lcm-url', lcm_url, '--no-plot',
           '--set', 'devices.frontcam="off"', '--set', 'devices.downcam="off"', '--set', 'behavior.budget=2000000']
    return subprocess.Popen(cmd + list(extra), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True), \
        tmp_path / 'logs' / 'test'


def test_mission_completes_with_everything_logged(tmp_path, lcm_url):
    p, run_dir = start(tmp_path, lcm_url)
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 0, out
    assert 'status      0 (ok)' in out
    assert 'Spinner' in out and 'instruction budget exceeded' in out   # stopped by its budget...
    assert 'GoTo[[3, 1, -1],0]             done' in out                # ...and the next behavior ran
    assert 'GoTo[[0, 0, -1],3.14159]       done' in out
    for f in ('mission.lcmlog', 'config.evaluated.conf', 'errors.log', 'events.log', 'state.log', 'behavior.log',
              'dvl.log', 'propulsion.log', 'dac.log', 'sim.log', 'summary.txt'):
        assert (run_dir / f).exists(), f
    assert 'depth.b = ' in (run_dir / 'config.evaluated.conf').read_text()
    assert processes_of(run_dir) == []
    # The recorded run, replayed into a behavior process alone, gives the same decisions, twice.
    for _ in range(2):
        r = subprocess.run([sys.executable, os.path.join(ROOT, 'script', 'auv-replay'), str(run_dir / 'mission.lcmlog')],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and r.stdout.startswith('identical ('), r.stdout + r.stderr


def test_a_killed_component_is_restarted_and_the_mission_completes(tmp_path, lcm_url):
    p, run_dir = start(tmp_path, lcm_url, x=6, warp=10)
    victim = wait_for_component(run_dir, 'dvl')
    assert victim, 'auv-dvl never started'
    time.sleep(1.0)
    os.kill(victim, signal.SIGKILL)
    t_kill = time.time()
    back = None
    while time.time() < t_kill + 5 and back is None:
        time.sleep(0.02)
        for pid, cmd in processes_of(run_dir):
            if component_name(cmd) == 'dvl' and pid != victim:
                back = time.time() - t_kill
    out, _ = p.communicate(timeout=180)
    # Back at once: the delay the supervisor chose is in its own words below (10 ms, its
    # first backoff); how soon the new process shows in /proc depends on the machine's load.
    assert back is not None, 'no new auv-dvl within 5 s of the kill:\n' + out
    assert p.returncode == 0, out
    assert 'restarts    dvl 1' in out
    assert 'dvl exited with status -9; restarting in 10 ms' in out


def test_sigterm_stops_everything(tmp_path, lcm_url):
    p, run_dir = start(tmp_path, lcm_url, x=20, warp=2)
    deadline = time.time() + 30
    events = run_dir / 'events.log'
    # Under way: the components are up and the mission has started.
    while time.time() < deadline and not (events.exists() and 'main()' in events.read_text()):
        time.sleep(0.1)
    assert len(processes_of(run_dir)) >= 6
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 143, out
    assert 'stopping on SIGTERM' in out
    assert processes_of(run_dir) == []
    assert 'stopped before the mission ended' in (run_dir / 'events.log').read_text()


def test_a_wrapped_component_is_stopped_with_its_wrapper(tmp_path, lcm_url):
    """A component started through a wrapper (launch.<key>, as a profiler or a remote shell
    is) that does not pass SIGTERM on: the shell here forks the dac and waits. Stopping the
    run stops the dac under it too, and killing the wrapper mid-mission takes the dac with
    it before the component is started again: a dac left running would go on holding the
    DAC module's link after the supervisor had let it go."""
    wrapper = 'launch.dmm32="sh -c \'\\"$0\\" \\"$@\\"; exit $?\'"'
    p, run_dir = start(tmp_path, lcm_url, x=20, warp=2, extra=['--set', wrapper])
    try:
        wrapped_dac_stops_with_its_wrapper(p, run_dir)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        for pid, _ in processes_of(run_dir):  # what a failure left behind
            os.kill(pid, signal.SIGKILL)


def wrapped_dac_stops_with_its_wrapper(p, run_dir):
    first = wait_for_component(run_dir, 'dac')
    assert first, 'auv-dac never started'
    shells = [pid for pid, cmd in processes_of(run_dir) if os.path.basename(cmd[0]) == 'sh']
    assert len(shells) == 1, processes_of(run_dir)
    os.kill(shells[0], signal.SIGKILL)  # the wrapper dies; the dac under it would live on
    deadline = time.time() + 20
    dacs = []
    while time.time() < deadline:
        dacs = [pid for pid, cmd in processes_of(run_dir) if component_name(cmd) == 'dac']
        if dacs and first not in dacs:
            break
        time.sleep(0.05)
    assert dacs and first not in dacs, 'the first dac (pid %d) outlived its wrapper: %s' % (first, dacs)
    assert len(dacs) == 1, dacs
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 143, out
    assert processes_of(run_dir) == [], out


def test_a_component_that_stops_heartbeating_is_restarted(tmp_path, lcm_url):
    p, run_dir = start(tmp_path, lcm_url, x=6, warp=5)
    victim = wait_for_component(run_dir, 'depth')
    assert victim, 'auv-depth never started'
    time.sleep(0.5)
    os.kill(victim, signal.SIGSTOP)  # alive, but silent
    out, _ = p.communicate(timeout=180)
    assert p.returncode == 0, out
    assert 'depth (pid %d) stopped heartbeating: killing it' % victim in out
    assert 'restarts    depth 1' in out


def test_a_component_that_fails_at_start_is_quoted(tmp_path, lcm_url):
    """The supervisor prints what the component itself said, not only where to look: the
    simulator refusing a configuration, and a mission that does not compile."""
    base = [sys.executable, RUN, '--config', os.path.join(ROOT, 'config', 'sim.conf'), '--warp', '5', '--no-plot',
            '--logs', str(tmp_path), '--lcm-url', lcm_url]
    p = subprocess.run(base + ['--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--run', 'badsim',
                               '--set', 'pool.bins=3'], capture_output=True, text=True, timeout=120)
    assert p.returncode != 0
    assert 'sim said:' in p.stdout and 'pool.bins (--set:1) is a real, expected a list of vectors' in p.stdout, \
        p.stdout
    bad = tmp_path / 'bad.auv'
    bad.write_text('main() { queueBehavior(new Nowhere()); }\n')
    p = subprocess.run(base + ['--mission', str(bad), '--run', 'badmission'], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode != 0
    said = [line for line in p.stdout.splitlines() if 'behavior said:' in line]
    assert said and any('Nowhere' in line for line in said), p.stdout


def linked_build(tmp_path):
    """A build that is the real one (auvtools.build_dir()), every file a symlink to it: its path."""
    import auvtools  # on the path from conftest
    real = str(auvtools.build_dir())
    build = tmp_path / 'build'
    (build / 'bin').mkdir(parents=True)
    for entry in os.listdir(real):
        if entry != 'bin':
            (build / entry).symlink_to(os.path.realpath(os.path.join(real, entry)))
    for name in os.listdir(os.path.join(real, 'bin')):
        (build / 'bin' / name).symlink_to(os.path.realpath(os.path.join(real, 'bin', name)))
    return build


def make_unrunnable(path):
    """path, a symlink to a program, becomes a copy of it without its execute bits (as a
    copy that lost its modes leaves it)."""
    data = path.read_bytes()
    path.unlink()
    path.write_bytes(data)
    path.chmod(0o644)


def test_a_program_that_cannot_be_run_is_named_and_nothing_is_left_running(tmp_path, lcm_url):
    """A component whose program is in the build but cannot be run (the altimeter's, not
    executable): the run does not start (69), the line names the component, the path and
    why, no traceback, and what had started is stopped. (A program missing from the build
    is skipped, and said so.)"""
    build = linked_build(tmp_path)
    make_unrunnable(build / 'bin' / 'auv-altimeter')
    env = dict(os.environ, AUV_BUILD=str(build))
    p = subprocess.run([sys.executable, RUN, '--config', os.path.join(ROOT, 'config', 'sim.conf'), '--warp', '5',
                        '--no-plot', '--logs', str(tmp_path / 'logs'), '--lcm-url', lcm_url, '--run', 'nobin',
                        '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv')],
                       capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 69, p.stdout + p.stderr
    assert 'cannot start altimeter: %s: Permission denied' % (build / 'bin' / 'auv-altimeter') in p.stdout, p.stdout
    assert 'Traceback' not in p.stdout + p.stderr
    assert processes_of(tmp_path / 'logs' / 'nobin') == []


def test_a_restart_that_cannot_run_the_program_is_tried_again(tmp_path, lcm_url, monkeypatch):
    """The DVL killed mid-mission while its program cannot be run: each try is named, the
    rest runs on, and once the program is back the DVL is restarted and the mission
    completes."""
    build = linked_build(tmp_path)
    monkeypatch.setenv('AUV_BUILD', str(build))
    p, run_dir = start(tmp_path, lcm_url, x=6, warp=10)
    victim = wait_for_component(run_dir, 'dvl')
    assert victim, 'auv-dvl never started'
    time.sleep(1.0)
    dvl = build / 'bin' / 'auv-dvl'
    real_dvl = os.path.realpath(dvl)
    make_unrunnable(dvl)
    os.kill(victim, signal.SIGKILL)
    time.sleep(0.5)  # several tries at 10, 20, 40 ... ms
    dvl.unlink()
    dvl.symlink_to(real_dvl)
    out, _ = p.communicate(timeout=180)
    assert 'cannot start dvl: %s: Permission denied' % dvl in out, out
    assert 'Traceback' not in out
    assert p.returncode == 0, out
    assert 'dvl restarted' in out
