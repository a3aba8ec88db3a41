"""The simulator draws the vision envelope's water and light (pool.turbidity,
pool.light, pool.water_colour, pool.tile_palette: docs/config/sim.md), and the
demo mission still completes in turbid water and dim light: judged on the
mission's outcome (the marker dropped on a bin), as test_demo_mission.py."""
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run_demo(tmp_path, lcm_url, *overrides, timeout=600):
    cmd = [sys.executable, os.path.join(ROOT, 'script', 'auv-run'), '--config', os.path.join(ROOT, 'config', 'sim.conf'),
           '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--warp', '5', '--run', 'demo',
           '--logs', str(tmp_path), '--lcm-url', lcm_url]
    for o in overrides:
        cmd += ['--set', o]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def test_demo_mission_completes_in_turbid_water_and_dim_light(tmp_path, lcm_url):
    p = run_demo(tmp_path, lcm_url, 'pool.turbidity=0.6', 'pool.light=0.5', 'pool.tile_palette="cyan"',
                 'pool.water_colour=[70, 150, 120]')
    out = p.stdout
    assert p.returncode == 0, out + p.stderr
    assert 'DropOnBin[90]                  done: dropped on a bin' in out, out
    marker = re.search(r'marker 1 landed at \[[-\d.]+, [-\d.]+\]: ([\d.]+) m from the nearest bin centre', out)
    assert marker and float(marker.group(1)) < 0.3, out


def test_bad_water_settings_stop_the_simulator_with_the_key_named(tmp_path, lcm_url):
    for bad, key in (('pool.tile_palette="plaid"', 'pool.tile_palette'), ('pool.turbidity=-1', 'pool.turbidity'),
                     ('pool.water_colour=[0, 300, 0]', 'pool.water_colour')):
        logs = tmp_path / key
        p = run_demo(logs, lcm_url, bad, timeout=120)
        assert p.returncode != 0
        # The supervisor points at the simulator's output, which names the key.
        sim_out = (logs / 'demo' / 'sim.out').read_text()
        assert key in sim_out, sim_out
