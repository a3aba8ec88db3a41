"""The simulator's altimeter and hydrophone board on their pseudo-terminals, read by
decoders written here (and the altimeter also by the project's auv-altimeter --dump),
checked against SIM_TRUTH."""
import json
import math
import os
import re
import struct
import subprocess

import pytest

from sensorkit import crc16_ccitt
from simrun import Sim, Truth, open_raw, read_for, run_on_sim_devices

LINE = re.compile(rb'^(\d{3}\.\d{3})m\r$')


def test_altimeter_lines_give_the_height_over_the_floor(bin_path, run_dir, proc_env, lcm_url, tmp_path):
    sets = ['sim.start_position=[1,1,-1.2]', 'sim.altimeter_spike=0', 'sim.altimeter_no_echo=0']
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets) as sim:
        truth = Truth(lcm_url)
        fd = open_raw(sim.devices['altimeter.device'])
        try:
            read_for(fd, 0.2)  # whatever queued before the test opened the line
            data = read_for(fd, 1.2)
        finally:
            os.close(fd)
        t = truth.latest()
        truth.close()
    lines = data.split(b'\n')[:-1]
    assert 9 <= len(lines) <= 15, '%d lines in 1.2 s at 10 Hz' % len(lines)
    values = []
    for line in lines:
        m = LINE.match(line)
        assert m, line
        values.append(float(m.group(1)))
    # The transducer is 0.1 m below the centre (sim.altimeter_offset).
    want = t.position[2] - 0.1 + 4.58
    assert sorted(values)[len(values) // 2] == pytest.approx(want, abs=0.03)
    cap = tmp_path / 'alt.txt'
    cap.write_bytes(data)
    res = subprocess.run([bin_path('altimeter'), '--dump', str(cap)], capture_output=True, text=True, timeout=20)
    assert res.returncode == 0, res.stderr
    decoded = [json.loads(x)['altitude_m'] for x in res.stdout.splitlines() if x.strip()]
    assert decoded == pytest.approx(values, abs=1e-9)


def test_altimeter_reports_no_echo_and_spikes_as_configured(bin_path, run_dir, proc_env):
    sets = ['sim.altimeter_spike=0.2', 'sim.altimeter_no_echo=0.2', 'sim.start_position=[1,1,-1]']
    with Sim(bin_path('sim'), run_dir, proc_env, warp=10, sets=sets) as sim:
        fd = open_raw(sim.devices['altimeter.device'])
        try:
            data = read_for(fd, 2.0)
        finally:
            os.close(fd)
    values = [float(LINE.match(x).group(1)) for x in data.split(b'\n')[:-1]]
    assert len(values) > 100
    zeros = sum(1 for v in values if v == 0)
    # The vehicle rises meanwhile: a reading is wild against the median of its neighbours.
    def local_median(i):
        near = sorted(v for v in values[max(0, i - 4):i + 5] if v)
        return near[len(near) // 2]
    wild = sum(1 for i, v in enumerate(values) if v and abs(v - local_median(i)) > 0.1)
    assert 0.1 * len(values) < zeros < 0.3 * len(values)
    assert 0.08 * len(values) < wild < 0.3 * len(values)


def decode_packets(data):
    """docs/protocols/acoustics.md: A5 5A, version, N, sequence, frequency, pairs, CRC over 2..4+N-1."""
    out, i = [], 0
    while True:
        j = data.find(b'\xa5\x5a', i)
        if j < 0 or len(data) - j < 4:
            return out
        n = data[j + 3]
        if len(data) - j < 4 + n + 2:
            return out
        body = data[j + 2:j + 4 + n]
        if crc16_ccitt(body) != struct.unpack_from('<H', data, j + 4 + n)[0]:
            i = j + 1
            continue
        seq, freq, pairs = struct.unpack_from('<HHB', data, j + 4)
        assert data[j + 2] == 1 and n == 5 + 6 * pairs
        tdoa = {}
        for k in range(pairs):
            a, b, ns = struct.unpack_from('<BBi', data, j + 9 + 6 * k)
            tdoa[(a, b)] = ns * 1e-9
        out.append({'sequence': seq, 'frequency': freq, 'tdoa': tdoa})
        i = j + 4 + n + 2


HYDROPHONES = [(0.1, 0.1, -0.2), (-0.1, 0.1, -0.2), (-0.1, -0.1, -0.2), (0.1, -0.1, -0.25)]


def test_acoustics_packets_carry_the_arrival_differences_of_the_array(bin_path, run_dir, proc_env, lcm_url):
    sets = ['sim.start_position=[2,1,-1.5]', 'sim.start_heading=1.0', 'pool.pinger=[12,6,-4]',
            'pool.pinger_period=0.2', 'sim.pinger_phase=0.1', 'sim.acoustics_dropout=0', 'sim.acoustics_noise=1e-7',
            'acoustics.hydrophones={%s}' % ', '.join('[%g, %g, %g]' % h for h in HYDROPHONES),
            'acoustics.speed_of_sound=1500']
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets) as sim:
        truth = Truth(lcm_url)
        fd = open_raw(sim.devices['acoustics.device'])
        try:
            read_for(fd, 0.3)
            data = read_for(fd, 1.5)
        finally:
            os.close(fd)
        t = truth.latest()
        truth.close()
    packets = decode_packets(data)
    assert 6 <= len(packets) <= 9, '%d pings in 1.5 s every 0.2 s' % len(packets)
    seqs = [p['sequence'] for p in packets]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    c, s = math.cos(t.heading), math.sin(t.heading)

    def arrival(h):
        x = t.position[0] + c * h[0] - s * h[1]
        y = t.position[1] + s * h[0] + c * h[1]
        z = t.position[2] + h[2]
        return math.dist((x, y, z), (12, 6, -4)) / 1500.0

    times = [arrival(h) for h in HYDROPHONES]
    for p in packets:
        assert p['frequency'] == 27000
        assert sorted(p['tdoa']) == [(a, b) for a in range(4) for b in range(a + 1, 4)]
        for (a, b), d in p['tdoa'].items():
            # 0.1 us of noise per arrival; the vehicle drifts a little during the capture
            assert d == pytest.approx(times[b] - times[a], abs=3e-6)
    # The pinger is ahead-left of forward here: the signs tell the direction.
    assert packets[-1]['tdoa'][(0, 1)] > 0


def test_the_acoustics_process_finds_the_pinger_from_the_simulated_packets(bin_path, run_dir, proc_env, lcm_url):
    """auv-acoustics on the simulator's line with the array of config/sim.conf: the PING's
    vehicle-frame direction, turned by the true heading, points at the pinger from the true
    position (no STATE here, so the process has no heading of its own for the world direction)."""
    from auv import ping_t
    sets = ['sim.start_position=[2,1,-1.5]', 'sim.start_heading=2.0', 'pool.pinger_period=0.25',
            'sim.pinger_phase=0.1']
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets):
        truth = Truth(lcm_url)
        pings = run_on_sim_devices(bin_path, 'acoustics', run_dir, proc_env, lcm_url, 'PING', ping_t, 2.5)
        t = truth.latest()
        truth.close()
    valid = [p for p in pings if p.valid]
    assert len(valid) >= 5, (len(pings), (run_dir / 'acoustics.out').read_text())
    want = [q - p for p, q in zip(t.position, t.pinger)]
    norm = math.sqrt(sum(w * w for w in want))
    c, s = math.cos(t.heading), math.sin(t.heading)
    for p in valid[-3:]:
        u = p.direction_vehicle
        world = (c * u[0] - s * u[1], s * u[0] + c * u[1], u[2])
        cos_angle = sum(a * b / norm for a, b in zip(world, want))
        assert cos_angle > math.cos(math.radians(5)), (list(u), want)


def test_altimeter_hears_a_wall_within_its_cone_first(bin_path, run_dir, proc_env):
    """0.15 m from the west wall, 1 m deep: a 10-degree cone meets the wall at 0.15 / sin(5 deg)
    = 1.72 m, before the floor 3.48 m below; a thin beam (the default) hears the floor."""
    def median_range(*sets):
        with Sim(bin_path('sim'), run_dir, proc_env, sets=['sim.start_position=[-4.85,0,-1]', 'sim.altimeter_spike=0',
                                                            'sim.altimeter_no_echo=0'] + list(sets)) as sim:
            fd = open_raw(sim.devices['altimeter.device'])
            try:
                data = read_for(fd, 1.0)
            finally:
                os.close(fd)
        values = sorted(float(LINE.match(x).group(1)) for x in data.split(b'\n')[:-1])
        assert len(values) >= 8
        return values[len(values) // 2]

    assert median_range('sim.altimeter_beam_angle=10') == pytest.approx(0.15 / math.sin(math.radians(5)), abs=0.05)
    assert median_range() == pytest.approx(4.58 - 1.1, abs=0.1)


POOL_WEST, POOL_EAST, POOL_SOUTH, POOL_NORTH = -5, 20, -5, 10  # config/sim.conf's pool


def pinger_images(p):
    """The pinger and its images in the surface and the four walls (image sources)."""
    x, y, z = p
    return {'direct': p, 'surface': (x, y, -z), 'west': (2 * POOL_WEST - x, y, z), 'east': (2 * POOL_EAST - x, y, z),
            'south': (x, 2 * POOL_SOUTH - y, z), 'north': (x, 2 * POOL_NORTH - y, z)}


def timed_packets(sim, truth, seconds):
    """(packet, the latest SIM_TRUTH when it was read) for every packet read within seconds."""
    import time
    fd = open_raw(sim.devices['acoustics.device'])
    out, buf = [], b''
    try:
        read_for(fd, 0.2)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            buf += read_for(fd, 0.01)
            packets = decode_packets(buf)
            if packets:
                t = truth.latest()
                out += [(p, t) for p in packets]
                buf = b''
    finally:
        os.close(fd)
    return out


def test_multipath_pings_carry_the_time_differences_of_a_reflected_path(bin_path, run_dir, proc_env, lcm_url):
    pinger = (12, 6, -4)
    sets = ['sim.start_position=[2,1,-1.5]', 'sim.start_heading=1.0', 'pool.pinger=[12,6,-4]',
            'pool.pinger_period=0.1', 'sim.pinger_phase=0.1', 'sim.acoustics_dropout=0', 'sim.acoustics_noise=1e-8',
            'sim.acoustics_multipath=0.5',
            'acoustics.hydrophones={%s}' % ', '.join('[%g, %g, %g]' % h for h in HYDROPHONES),
            'acoustics.speed_of_sound=1500']
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets) as sim:
        truth = Truth(lcm_url)
        got = timed_packets(sim, truth, 3.0)
        truth.close()
    assert len(got) >= 20
    paths = []
    for p, t in got:
        c, s = math.cos(t.heading), math.sin(t.heading)
        where = [(t.position[0] + c * h[0] - s * h[1], t.position[1] + s * h[0] + c * h[1], t.position[2] + h[2])
                 for h in HYDROPHONES]
        # Every pair's difference from each candidate source, the worst pair counting.
        misfit = {name: max(abs(d - (math.dist(where[b], src) - math.dist(where[a], src)) / 1500.0)
                            for (a, b), d in p['tdoa'].items())
                  for name, src in pinger_images(pinger).items()}
        best = min(misfit, key=misfit.get)
        # The vehicle moves a little between the truth and the ping: 3 us of slack, while the
        # paths here differ by more than 8 us.
        assert misfit[best] < 3e-6, misfit
        paths.append(best)
    direct = paths.count('direct')
    assert 0.25 * len(paths) < direct < 0.75 * len(paths), paths
    assert len(set(paths) - {'direct'}) >= 2, paths  # more than one reflector answered


def test_the_pinger_period_jitters_as_configured(bin_path, run_dir, proc_env, lcm_url):
    """Intervals between pings in simulated time (the SIM_TRUTH when each packet was read,
    50 a second): about the period with the configured spread, and steady without jitter."""
    def intervals(*sets):
        with Sim(bin_path('sim'), run_dir, proc_env, warp=2,
                 sets=['pool.pinger_period=0.5', 'sim.acoustics_dropout=0'] + list(sets)) as sim:
            truth = Truth(lcm_url)
            got = timed_packets(sim, truth, 6.0)
            truth.close()
        seqs = [p['sequence'] for p, _ in got]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
        times = [t.utime * 1e-6 for _, t in got]
        return [b - a for a, b in zip(times, times[1:])]

    def mean_and_spread(x):
        m = sum(x) / len(x)
        return m, math.sqrt(sum((v - m) ** 2 for v in x) / (len(x) - 1))

    mean, spread = mean_and_spread(intervals('sim.pinger_jitter=0.1'))
    assert mean == pytest.approx(0.5, abs=0.06) and 0.06 < spread < 0.16, (mean, spread)
    # Steady: nearly every interval is the period, to the 20 ms the truth and the reads are
    # spaced at. Counted, not a spread: a read the test's own thread made late (an ordinary
    # user's run, in the ordinary class) lengthens one interval and shortens the next, and one
    # such pair made a spread of 0.11 s. With the jitter above, about a third would be this near.
    steady = intervals()
    near = [d for d in steady if abs(d - 0.5) <= 0.04]
    assert len(near) >= 0.8 * len(steady) and len(steady) >= 15, steady
