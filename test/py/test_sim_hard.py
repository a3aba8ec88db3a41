"""The harder pool (config/sim-hard.conf: a 0.2 m/s current with gusts, murky water, dim
light, thrusters with lag and a dead band, multipath pings, weak DVL beams) and a mission that survives it: the demo
completes, judged on the simulator's truth, with the controller's disturbance estimate on."""
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run_demo(tmp_path, lcm_url, config, *overrides):
    cmd = [sys.executable, os.path.join(ROOT, 'script', 'auv-run'), '--config', os.path.join(ROOT, 'config', config),
           '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--warp', '5', '--run', 'hard',
           '--logs', str(tmp_path), '--lcm-url', lcm_url, '--no-plot']
    for o in overrides:
        cmd += ['--set', o]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_the_demo_completes_in_the_hard_pool(tmp_path, lcm_url):
    p = run_demo(tmp_path, lcm_url, 'sim-hard.conf')
    out = p.stdout
    assert p.returncode == 0, out + p.stderr
    assert 'DropOnBin[90]                  done: dropped on a bin' in out, out
    marker = re.search(r'marker 1 landed at \[[-\d.]+, [-\d.]+\]: ([\d.]+) m from the nearest bin centre', out)
    assert marker and float(marker.group(1)) < 0.3, out
    pinger = re.search(r'score\s+([\d.]+) m from the pinger', out)
    assert pinger and float(pinger.group(1)) < 1.5, out
    # The water really moved: the evaluated configuration has the current and the estimate.
    evaluated = (tmp_path / 'hard' / 'config.evaluated.conf').read_text()
    assert 'sim.current = [0.14, 0.14, 0]' in evaluated and 'propulsion.ki_velocity = 1' in evaluated
    assert 'sim.acoustics_multipath = 0.15' in evaluated and 'sim.dvl_weak_beam_loss = 0.5' in evaluated
    assert 'sweep.current_speed = {0.1, 0.3}' in evaluated  # the ranges a sweep of this pool draws from
