"""auv-dvl driven through a pseudo-terminal by a test writer (and from recordings),
its DVL and STATE messages decoded with the Python lcm module."""
import math
import os
import time
from pathlib import Path

import pytest

from auv import depth_t, dvl_t, heartbeat_t, log_entry_t, vehicle_state_t
from sensorkit import Device, Process, collector_fixture, counters, pd0_ensemble, pd0_ensembles_of

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / 'data' / 'dvl'
CHANNELS = {'DVL': dvl_t, 'STATE': vehicle_state_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t}


def conf(device, extra=''):
    return '''dvl {
zero_heading = -3*PI/4;
angle_to_forward = 3*PI/4;
offset_from_center = [0,0.25,0];
start_pos = [1,2,0];
device = "%s";
baud = 115200;
%s
}
''' % (device, extra)


bus = collector_fixture(CHANNELS)


def test_capture_through_pty_with_garbage_and_bad_checksum(bin_path, run_dir, proc_env, lcm_url, bus):
    dev = Device(run_dir, 'dvl')
    proc = Process(bin_path('dvl'), conf(dev.path), run_dir, proc_env, lcm_url)
    try:
        # The process starts the instrument pinging.
        assert b'CS\r' in dev.read_until(b'CS\r', 5), proc.output()
        ensembles = pd0_ensembles_of(DATA / 'winriver01.PD0')[:12]
        stream = b'\x00garbage\x7f\x7f\x01'
        for i, e in enumerate(ensembles):
            if i == 4:
                bad = bytearray(e)
                bad[100] ^= 0xFF
                stream += bytes(bad)  # a bad checksum: rejected, the next one still read
            else:
                stream += e
            stream += bytes([0x7F, 0x13, 0x7F]) * i
        dev.write(stream[:3000], chunk=1)  # the first part one byte at a time
        dev.write(stream[3000:], chunk=997)
        got = bus.wait('DVL', count=11, timeout=10)
        import json
        want = [json.loads(l) for l in (REPO / 'test' / 'regress' / 'dvl' / 'winriver01.PD0.jsonl').read_text().splitlines()[:12]]
        del want[4]
        assert [m.ensemble for m in got] == [w['ensemble'] for w in want]
        for m, w in zip(got, want):
            valid = list(m.bt_valid)  # lcm decodes boolean arrays lazily
            assert m.coord == dvl_t.COORD_SHIP
            assert abs(m.heading - math.radians(w['heading_deg'])) < 1e-9
            assert abs(m.pitch - math.radians(w['pitch_deg'])) < 1e-9
            for k in range(4):
                v = w['bt_velocity_mps'][k]
                assert valid[k] == (v is not None)
                assert m.bt_velocity[k] == (0.0 if v is None else pytest.approx(v))
            assert all(math.isfinite(x) for x in list(m.velocity_vehicle) + list(m.bt_velocity) + [m.altitude])
        assert got[-1].bad_checksums == 1
        states = bus.wait('STATE', lambda s: s.velocity_valid, timeout=5)
        assert states and states[-1].heading_valid
        hb = bus.wait('HEARTBEAT', lambda h: h.name == 'dvl' and counters(h).get('ensembles', 0) >= 11, timeout=3)
        assert hb, 'no heartbeat with the ensembles counted'
        c = counters(hb[-1])
        assert c['bad_checksums'] == 1 and c['garbage_bytes'] > 0
        errs = bus.wait('ERROR', lambda e: 'bad checksum' in e.message, timeout=3)
        assert errs and errs[0].where == dev.path
    finally:
        assert proc.stop() == 0
        dev.close()


def test_dead_reckoning_and_depth_through_pty(bin_path, run_dir, proc_env, lcm_url, bus):
    """A straight run at 0.5 m/s with the example mounting: the compass reads 90 deg, so
    the world heading is 0 (x east); z comes from DEPTH, not from the DVL."""
    dev = Device(run_dir, 'dvl')
    proc = Process(bin_path('dvl'), conf(dev.path), run_dir, proc_env, lcm_url)
    try:
        dev.read_until(b'CS\r', 5)
        # The vehicle moves forward at 0.5 m/s; the DVL is turned 3pi/4 from forward, so it
        # sees itself moving at 0.5 m/s along its own (cos -3pi/4, sin -3pi/4) direction
        # (forward, left); the bottom moves the opposite way: starboard = left_dvl, forward = -fwd_dvl.
        a = 3 * math.pi / 4
        fwd, left = 0.5 * math.cos(-a), 0.5 * math.sin(-a)
        bt = [left * 1000, -fwd * 1000, 0, None]  # a 3-beam solution: no error velocity
        d = depth_t()
        d.depth, d.depth_rate, d.valid, d.source = 2.0, 0.1, True, 0
        t0 = time.monotonic()
        for k in range(24):  # 3 s at 8 Hz
            d.utime = int(time.time() * 1e6)
            bus.publish('DEPTH', d)
            dev.write(pd0_ensemble(k + 1, 90.0, bt_mm_s=bt, bt_range_cm=(350, 350, 350, 0)))
            time.sleep(max(0, t0 + (k + 1) * 0.125 - time.monotonic()))
        states = bus.wait('STATE', lambda s: s.velocity_valid, count=20, timeout=5)
        assert len(states) >= 20
        s = states[-1]
        assert abs(s.heading) < 1e-6
        assert abs(s.velocity[0] - 0.5) < 0.005 and abs(s.velocity[1]) < 0.005
        # Position: x from 1 by 0.5 m/s over the DVL time since the second ensemble (the
        # first has no yaw rate yet, so no lever-arm correction and no velocity); y stays at 2.
        dvls = bus.get('DVL')
        assert not dvls[0].bottom_lock and dvls[1].bottom_lock
        span = (dvls[-1].utime - dvls[1].utime) * 1e-6
        assert abs(s.position[0] - (1 + 0.5 * span)) < 0.05
        assert abs(s.position[1] - 2.0) < 0.01
        assert s.position_valid and s.depth_valid
        assert s.position[2] == -2.0 and s.velocity[2] == -0.1 and s.depth == 2.0
        assert abs(s.altitude - 3.5) < 1e-9 and s.altitude_valid
        assert abs(dvls[-1].velocity_vehicle[0] - 0.5) < 0.005
        # Lock lost: the state says so, never a stale velocity as fresh.
        dev.write(pd0_ensemble(100, 90.0, bt_mm_s=[None] * 4))
        lost = bus.wait('STATE', lambda s: not s.velocity_valid and s.dvl_utime > dvls[-1].utime, timeout=3)
        assert lost and lost[0].velocity[0] == 0.0 and lost[0].position_valid
        # DVL silent: STATE keeps coming (10 Hz), heading and velocity marked invalid once stale.
        stale = bus.wait('STATE', lambda s: not s.heading_valid, timeout=4)
        assert stale
    finally:
        proc.stop()
        dev.close()


def test_ensembles_read_in_batches_keep_the_instruments_timing(bin_path, run_dir, proc_env, lcm_url, bus):
    """The vehicle turns on the spot at 0.3 rad/s; the DVL, 0.25 m to the left of the
    centre, moves at w x r. Its ensembles, 120 ms apart on its own clock, reach the process
    six at a time (a late read, a backlog in the line): the yaw rate, and with it the
    lever-arm correction, come from the instrument's clock, not from arrival times
    microseconds apart (which once made the centre's velocity 80 m/s)."""
    dev = Device(run_dir, 'dvl')
    proc = Process(bin_path('dvl'), conf(dev.path), run_dir, proc_env, lcm_url)
    try:
        dev.read_until(b'CS\r', 5)
        w, a, dt = 0.3, 3 * math.pi / 4, 0.12
        vx, vy = -w * 0.25, 0.0  # the DVL's velocity in the vehicle frame (w x r, r = [0, 0.25])
        fwd = math.cos(a) * vx + math.sin(a) * vy
        left = -math.sin(a) * vx + math.cos(a) * vy
        bt = [left * 1000, -fwd * 1000, 0, None]
        n = 24
        for batch in range(n // 6):
            stream = b''
            for k in range(batch * 6, batch * 6 + 6):
                hundredths = round(k * dt * 100)
                rtc = (26, 12, 14, 6, hundredths // 6000, hundredths // 100 % 60, hundredths % 100)
                heading = 90.0 - math.degrees(w * k * dt)  # the compass turns clockwise as the vehicle turns left
                stream += pd0_ensemble(k + 1, heading, bt_mm_s=bt, bt_range_cm=(350, 350, 350, 0), rtc=rtc)
            dev.write(stream)
            time.sleep(6 * dt)
        dvls = bus.wait('DVL', lambda m: m.ensemble == n, timeout=5)
        assert dvls, proc.output()
        dvls = bus.get('DVL')
        assert len(dvls) == n
        # Within a batch, arrivals are close together; the velocities are still the centre's (0).
        assert min(b.utime - a.utime for a, b in zip(dvls, dvls[1:])) < 20000
        locked = [m for m in dvls if m.bottom_lock]
        assert len(locked) >= n - 2
        for m in locked:
            assert math.hypot(m.velocity_vehicle[0], m.velocity_vehicle[1]) < 0.02, (m.ensemble, m.velocity_vehicle)
        states = [s for s in bus.get('STATE') if s.heading_valid and s.dvl_utime >= dvls[2].utime]
        assert states
        for s in states:
            assert abs(s.angular_velocity - w) < 0.03 * w, s.angular_velocity
            assert math.hypot(s.velocity[0], s.velocity[1]) < 0.02
    finally:
        proc.stop()
        dev.close()


def test_device_disappears_and_returns(bin_path, run_dir, proc_env, lcm_url, bus):
    dev = Device(run_dir, 'dvl')
    proc = Process(bin_path('dvl'), conf(dev.path), run_dir, proc_env, lcm_url)
    try:
        dev.read_until(b'CS\r', 5)
        dev.write(pd0_ensemble(1, 10.0, bt_mm_s=[1, 2, 3, 4]))
        assert bus.wait('DVL', lambda m: m.ensemble == 1, timeout=5)
        dev.detach()  # the instrument goes away: EIO on the terminal
        errs = bus.wait('ERROR', lambda e: e.where == dev.path, timeout=5)
        assert errs, proc.output()
        assert proc.alive()
        dev.attach()  # back, on a new terminal behind the same name
        assert b'CS\r' in dev.read_until(b'CS\r', 8), proc.output()
        dev.write(pd0_ensemble(2, 10.0, bt_mm_s=[1, 2, 3, 4]))
        assert bus.wait('DVL', lambda m: m.ensemble == 2, timeout=5)
        hb = bus.wait('HEARTBEAT', lambda h: h.name == 'dvl' and counters(h).get('reopens', 0) >= 1, timeout=3)
        assert hb
    finally:
        assert proc.stop() == 0
        dev.close()


def test_device_never_appears(bin_path, run_dir, proc_env, lcm_url, bus):
    missing = str(run_dir / 'no-such-tty')
    proc = Process(bin_path('dvl'), conf(missing), run_dir, proc_env, lcm_url)
    try:
        errs = bus.wait('ERROR', lambda e: e.where == missing and 'cannot open' in e.message, timeout=5)
        assert errs
        hb = bus.wait('HEARTBEAT', lambda h: h.name == 'dvl' and counters(h).get('open_failures', 0) >= 2, timeout=5)
        assert hb and hb[-1].status == 'no device'
        assert len([e for e in bus.get('ERROR') if e.where == missing]) == 1  # reported once, not every retry
        assert not bus.get('DVL')
    finally:
        assert proc.stop() == 0


def test_file_replay_fast_records_raw_bytes(bin_path, run_dir, proc_env, lcm_url, bus):
    src = DATA / 'RDI_test01.000'
    out = run_dir / 'raw.pd0'
    proc = Process(bin_path('dvl'), conf(src, 'replay = "fast"; output = "%s";' % out), run_dir, proc_env, lcm_url)
    try:
        got = bus.wait('DVL', count=22, timeout=5)
        assert len(got) == 22
        assert all(not m.bottom_lock for m in got)  # no bottom track in this capture
        assert got[0].coord == dvl_t.COORD_BEAM
        hb = bus.wait('HEARTBEAT', lambda h: h.name == 'dvl' and h.status == 'replay finished', timeout=3)
        assert hb
        assert out.read_bytes() == src.read_bytes()  # every byte read, recorded: replayable exactly
    finally:
        assert proc.stop() == 0


def test_file_replay_at_recorded_pace(bin_path, run_dir, proc_env, lcm_url, bus):
    """RDI_test01's ensembles are 0.5 s apart by their clock; at warp 5 that is 0.1 s."""
    env = dict(proc_env, AUV_WARP='5')
    proc = Process(bin_path('dvl'), conf(DATA / 'RDI_test01.000'), run_dir, env, lcm_url)
    try:
        got = bus.wait('DVL', count=8, timeout=10)
        assert len(got) == 8
        arrivals = [t for t, _ in bus.timed('DVL')[:8]]
        gaps = sorted(b - a for a, b in zip(arrivals, arrivals[1:]))
        median = gaps[len(gaps) // 2]
        assert 0.06 < median < 0.2, gaps
        span = (got[-1].utime - got[0].utime) * 1e-6  # clock time: 7 gaps of 0.5 s
        assert 3.0 < span < 4.5
    finally:
        proc.stop()
