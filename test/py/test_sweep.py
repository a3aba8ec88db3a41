"""script/auv-sweep: worlds drawn from the documented ranges, each run as its own mission,
side by side on this machine and on a Dask cluster's workers; the report and the re-run."""
import importlib.machinery
import importlib.util
import json
import math
import os
import socket
import subprocess
import sys
import time

import pytest

from conftest import ROOT

SWEEP = ROOT / 'script' / 'auv-sweep'


def load_sweep():
    loader = importlib.machinery.SourceFileLoader('auv_sweep', str(SWEEP))
    spec = importlib.util.spec_from_loader('auv_sweep', loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def test_worlds_are_drawn_from_the_ranges_and_named_for_good():
    sw = load_sweep()
    worlds = [sw.draw_world(3, i, sw.RANGES) for i in range(200)]
    assert worlds[17] == sw.draw_world(3, 17, sw.RANGES)            # the id names the world
    assert worlds[17] != sw.draw_world(4, 17, sw.RANGES)
    assert len({w['noise_seed'] for w in worlds}) == 200
    for w in worlds:
        assert 1 <= len(w['bins']) <= 2
        for x, y, yaw in w['bins']:
            assert 3 <= x <= 7 and -1 <= y <= 3 and -math.pi <= yaw <= math.pi
        if len(w['bins']) == 2:
            (x1, y1, _), (x2, y2, _) = w['bins']
            assert math.hypot(x1 - x2, y1 - y2) >= sw.MIN_BIN_SPACING
        assert 9 <= w['pinger'][0] <= 18 and -4.2 <= w['pinger'][2] <= -3
        assert 0.01 <= w['dvl_dropout'] <= 0.05
    # Both bin counts and the whole yaw range occur.
    assert {len(w['bins']) for w in worlds} == {1, 2}
    yaws = [b[2] for w in worlds for b in w['bins']]
    assert min(yaws) < -2.5 and max(yaws) > 2.5
    # The kind pool has none of the sensors' harder faults; the hard pool's section draws them.
    assert all(w[k] == 0 for w in worlds for k in sw.SENSOR_FAULTS)
    hard = sw.ranges_from({'sweep.acoustics_multipath': [0.05, 0.25], 'sweep.hull_sway': [1, 4]})
    hw = sw.draw_world(3, 17, hard)
    assert 0.05 <= hw['acoustics_multipath'] <= 0.25 and 1 <= hw['hull_sway'] <= 4
    assert hw['bins'] == worlds[17]['bins']  # drawn after the rest: the same bins and pinger
    assert 'sim.acoustics_multipath=%r' % hw['acoustics_multipath'] in sw.overrides(hw)
    # A configuration's sweep section narrows a range; a bad one is named.
    narrowed = sw.ranges_from({'sweep.bin_x': [4, 4.5], 'pool.depth': 4})
    assert all(4 <= b[0] <= 4.5 for i in range(50) for b in sw.draw_world(1, i, narrowed)['bins'])
    with pytest.raises(SystemExit, match='sweep.bin_q is not a sweep range'):
        sw.ranges_from({'sweep.bin_q': [1, 2]})
    with pytest.raises(SystemExit, match=r'sweep.bin_x must be \{low, high\}'):
        sw.ranges_from({'sweep.bin_x': [5, 4]})


def test_summary_read_and_failures_named():
    sw = load_sweep()
    text = '''
== mission summary: run x
status      0 (ok)
behaviors
  Dive[1]                        done
  Waypoint[[3, 1, -1],0]         done
  SearchBins                     timed out: no bin seen
  Surface                        done
errors      0 reported on ERROR
restarts    none
score       0.38 m from the pinger (horizontal) at the end, 0.09 m deep
'''
    r = sw.parse_summary(text)
    assert r['status'] == 0 and r['pinger_m'] == 0.38 and r['marker_m'] is None
    assert r['behaviors'][1] == ['Waypoint[[3, 1, -1],0]', 'done']
    assert r['behaviors'][2] == ['SearchBins', 'timed out: no bin seen']
    assert sw.cause_of(r) == 'SearchBins timed out: no bin seen'
    r = sw.parse_summary(text.replace('timed out: no bin seen', 'bin seen at [1, 2, 3]') +
                         'score       marker 1 landed at [3.00, 1.99]: 0.41 m from the nearest bin centre\n')
    assert r['marker_m'] == 0.41 and sw.cause_of(r) == 'marker 0.4 m or more from a bin'


def read_worlds(out):
    return [json.loads(line) for line in (out / 'worlds.jsonl').read_text().splitlines()]


def check_report(out, n):
    report = (out / 'report.txt').read_text()
    worlds = read_worlds(out)
    assert len(worlds) == n
    ok = sum(w['success'] for w in worlds)
    assert 'success     %d of %d' % (ok, n) in report, report
    assert 'missions per core-hour' in report
    assert (out / 'sweep.png').stat().st_size > 10000
    for w in worlds:
        # Each world ran its mission to the supervisor's summary, and was judged by its scores.
        assert w['status'] is not None, w
        assert w['cpu_s'] > 1, w
        assert w['success'] == (w['status'] == 0 and w['marker_m'] is not None and w['marker_m'] < 0.3 and
                                w['pinger_m'] is not None and w['pinger_m'] < 1.5)
        assert w['success'] or w['cause'] and os.path.isdir(w['logs'])
    return worlds, report


def test_two_worlds_side_by_side_then_one_rerun(tmp_path):
    out = tmp_path / 'sweep'
    p = subprocess.run([sys.executable, str(SWEEP), '--n', '2', '--jobs', '2', '--seed', '11', '--warp', '5',
                        '--out', str(out)], capture_output=True, text=True, timeout=900)
    assert p.returncode in (0, 1), p.stdout + p.stderr
    worlds, report = check_report(out, 2)
    assert {w['id'] for w in worlds} == {'11-0', '11-1'}
    # The two ran at once, each on its own LCM port: the sweep took less than the two one after the other.
    import re
    swept = float(re.search(r'over (\d+) s of wall time', report).group(1))
    assert swept < 0.9 * sum(w['wall_s'] for w in worlds), (swept, [w['wall_s'] for w in worlds])
    again = tmp_path / 'again'
    p = subprocess.run([sys.executable, str(SWEEP), '--rerun', '11-1', '--warp', '5', '--out', str(again)],
                       capture_output=True, text=True, timeout=900)
    assert p.returncode in (0, 1), p.stdout + p.stderr
    (w,) = read_worlds(again)
    assert w['id'] == '11-1' and w['world'] == [x for x in worlds if x['id'] == '11-1'][0]['world']
    assert os.path.isdir(w['logs']) and os.path.exists(os.path.join(w['logs'], 'mission.lcmlog'))


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_worlds_handed_to_a_dask_cluster(tmp_path):
    port = free_port()
    bindir = os.path.dirname(sys.executable)
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON='False')
    sched = subprocess.Popen([os.path.join(bindir, 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                              '--no-dashboard'], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    workers = []
    try:
        addr = 'tcp://127.0.0.1:%d' % port
        for _ in range(2):
            workers.append(subprocess.Popen([os.path.join(bindir, 'dask'), 'worker', addr, '--nthreads', '1',
                                             '--no-dashboard', '--no-nanny'],
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        from dask.distributed import Client
        with Client(addr, timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
            worker_pids = {pid for pid in c.run(os.getpid).values()}
        assert {w.pid for w in workers} == worker_pids
        out = tmp_path / 'dask'
        p = subprocess.run([sys.executable, str(SWEEP), '--n', '2', '--seed', '12', '--warp', '5', '--out', str(out),
                            '--scheduler', addr], capture_output=True, text=True, timeout=900)
        assert p.returncode in (0, 1), p.stdout + p.stderr
        worlds, _ = check_report(out, 2)
        ran_in = {int(w['ran_on'].rsplit(':', 1)[1]) for w in worlds}
        assert ran_in <= worker_pids and p.returncode in (0, 1), (ran_in, worker_pids)
    finally:
        for proc in workers + [sched]:
            proc.terminate()
        for proc in workers + [sched]:
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
