"""auv-acoustics driven through a pseudo-terminal by a test writer sending the board's
packets (docs/protocols/acoustics.md); PING decoded with the Python lcm module."""
import math
import time

import numpy as np
import pytest

from auv import heartbeat_t, log_entry_t, ping_t, vehicle_state_t
from sensorkit import acoustics_packet, collector_fixture, counters, start_on_device

HYDROPHONES = [[0.15, 0, 0], [-0.1, 0.12, 0], [-0.1, -0.12, 0], [0, 0, -0.15]]
C = 1482.0


def conf(device):
    return '''acoustics {
device = "%s";
hydrophones = {%s};
speed_of_sound = %g;
max_residual = 2e-6;
}
''' % (device, ', '.join('[%g, %g, %g]' % tuple(h) for h in HYDROPHONES), C)


def pairs_for(bearing, elevation):
    u = np.array([math.cos(elevation) * math.cos(bearing), math.cos(elevation) * math.sin(bearing),
                  math.sin(elevation)])
    p = np.array(HYDROPHONES)
    return [(a, b, -float((p[b] - p[a]) @ u) / C) for a in range(4) for b in range(a + 1, 4)]


bus = collector_fixture({'PING': ping_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})


def test_direction_vehicle_and_world(bin_path, run_dir, proc_env, lcm_url, bus):
    dev, proc = start_on_device(bus, bin_path, 'acoustics', conf, run_dir, proc_env, lcm_url, 'hydro')
    try:
        # No state yet: the vehicle-frame direction, no world direction.
        dev.write(b'\xa5\x00garbage' + acoustics_packet(1, 30000, pairs_for(0.8, -0.3)))
        first = bus.wait('PING', timeout=3)
        assert first and first[0].valid and not first[0].world_valid
        assert first[0].bearing == pytest.approx(0.8, abs=1e-4)
        assert first[0].elevation == pytest.approx(-0.3, abs=1e-4)
        assert first[0].frequency == 30000 and first[0].sequence == 1 and first[0].n_pairs == 6
        # With the vehicle heading pi/2 the world bearing is heading + bearing.
        s = vehicle_state_t()
        s.utime, s.heading, s.heading_valid = int(time.time() * 1e6), math.pi / 2, True
        for _ in range(3):
            bus.publish('STATE', s)
            time.sleep(0.05)
        dev.write(acoustics_packet(2, 30000, pairs_for(0.8, -0.3)), chunk=1)
        got = bus.wait('PING', lambda m: m.sequence == 2, timeout=3)
        assert got and got[0].world_valid
        assert got[0].world_bearing == pytest.approx(math.pi / 2 + 0.8, abs=1e-4)
        w = got[0].direction_world
        assert math.atan2(w[1], w[0]) == pytest.approx(math.pi / 2 + 0.8, abs=1e-4)
        assert math.hypot(*w) == pytest.approx(1.0, abs=1e-9)
    finally:
        assert proc.stop() == 0
        dev.close()


def test_inconsistent_and_corrupt_packets(bin_path, run_dir, proc_env, lcm_url, bus):
    dev, proc = start_on_device(bus, bin_path, 'acoustics', conf, run_dir, proc_env, lcm_url, 'hydro')
    try:
        bad = pairs_for(0.2, -0.5)
        bad[0] = (0, 1, -bad[0][2] + 40e-6)  # no plane wave fits this
        corrupt = bytearray(acoustics_packet(4, 30000, pairs_for(0.2, -0.5)))
        corrupt[12] ^= 1
        dev.write(acoustics_packet(3, 30000, bad) + bytes(corrupt) + acoustics_packet(5, 30000, pairs_for(0.2, -0.5)))
        got = bus.wait('PING', count=2, timeout=3)
        assert [m.sequence for m in got] == [3, 5]
        assert not got[0].valid and got[1].valid
        assert all(math.isfinite(x) for x in [got[0].bearing, got[0].elevation, got[0].residual])
        assert bus.wait('ERROR', lambda e: 'ping 3 rejected' in e.message and e.where == dev.path, timeout=2)
        hb = bus.wait('HEARTBEAT', lambda h: h.name == 'acoustics' and counters(h).get('bad_checksums') == 1, timeout=3)
        assert hb and counters(hb[-1])['rejected'] == 1
    finally:
        assert proc.stop() == 0
        dev.close()
