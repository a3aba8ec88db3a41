"""auv-depth fed DAC_IN (or ALTIMETER) by the test; DEPTH decoded with the Python lcm module."""
import math
import time

import pytest

from auv import altitude_t, dac_in_t, depth_t, log_entry_t
from sensorkit import Collector, Process, collector_fixture

CONF = 'depth {\na = 0.4;\nb = 0.5/(0.5-a);\nchannel = 13;\nuse_altimeter = "%s";\nbottom = 4.58;\n}\n'


bus = collector_fixture({'DEPTH': depth_t, 'ERROR': log_entry_t})


def dac(volts13, connected=True):
    m = dac_in_t()
    m.utime = int(time.time() * 1e6)
    m.n = 16
    m.volts = [0.0] * 16
    m.volts[13] = volts13
    m.supply_voltage = 33.0
    m.connected = connected
    m.digital_out = 0
    return m


def test_depth_from_pressure_and_filtered_rate(bin_path, run_dir, proc_env, lcm_url, bus):
    proc = Process(bin_path('depth'), CONF % 'no', run_dir, proc_env, lcm_url)
    try:
        time.sleep(0.5)
        # Descending at 0.2 m/s: depth = b (v - a) with b = 5, so volts rise by 0.04 V/s; 25 Hz.
        t0 = time.monotonic()
        for k in range(50):
            bus.publish('DAC_IN', dac(0.4 + 0.04 * k * 0.04))
            time.sleep(max(0, t0 + (k + 1) * 0.04 - time.monotonic()))
        got = bus.wait('DEPTH', lambda m: m.valid, count=45, timeout=3)
        assert len(got) >= 45
        last = got[-1]
        assert last.depth == pytest.approx(5 * (0.4 + 0.04 * 49 * 0.04 - 0.4), abs=1e-9)
        assert last.source == depth_t.SOURCE_PRESSURE and last.volts == pytest.approx(0.4784)
        assert last.depth_rate == pytest.approx(0.2, rel=0.15)
        # A spike in one sample moves the filtered rate far less than the raw difference would.
        bus.publish('DAC_IN', dac(0.4784 + 0.2))  # +1 m in 40 ms: 25 m/s raw
        time.sleep(0.04)
        spike = bus.wait('DEPTH', lambda m: m.valid and m.depth > last.depth + 0.5, timeout=2)
        assert spike and spike[0].depth_rate < 5.0
        # The module stops answering: invalid depth, never NaN.
        bus.publish('DAC_IN', dac(0.5, connected=False))
        bad = bus.wait('DEPTH', lambda m: not m.valid, timeout=2)
        assert bad and math.isfinite(bad[0].depth) and bad[0].depth_rate == 0.0
        assert bus.wait('ERROR', lambda e: 'not answering' in e.message, timeout=2)
    finally:
        assert proc.stop() == 0


def test_silence_gives_invalid_depth_at_10hz(bin_path, run_dir, proc_env, lcm_url, bus):
    proc = Process(bin_path('depth'), CONF % 'no', run_dir, proc_env, lcm_url)
    try:
        time.sleep(0.3)
        bus.publish('DAC_IN', dac(0.6))
        assert bus.wait('DEPTH', lambda m: m.valid, timeout=2)
        first_valid = next(i for i, m in enumerate(bus.get('DEPTH')) if m.valid)
        # DEPTH keeps coming (10 Hz once the input is 0.5 s old), marked invalid, never the old value as fresh.
        msgs = bus.wait('DEPTH', count=first_valid + 1 + 10, timeout=5)
        after = msgs[first_valid + 1:]
        assert len(after) >= 10 and not any(m.valid for m in after)
        assert all(m.depth == pytest.approx(1.0) for m in after)
    finally:
        proc.stop()


def test_depth_from_altimeter(bin_path, run_dir, proc_env, lcm_url):
    c = Collector(lcm_url, {'DEPTH': depth_t})
    proc = Process(bin_path('depth'), CONF % 'yes', run_dir, proc_env, lcm_url)
    try:
        time.sleep(0.5)
        a = altitude_t()
        a.utime, a.altitude, a.raw, a.status, a.format = int(time.time() * 1e6), 1.5, 1.5, 0, 0
        c.publish('ALTIMETER', a)
        got = c.wait('DEPTH', lambda m: m.valid, timeout=2)
        assert got and got[0].depth == pytest.approx(4.58 - 1.5)
        assert got[0].source == depth_t.SOURCE_ALTIMETER and got[0].volts == 0.0
        a.status = altitude_t.STATUS_NO_ECHO
        c.publish('ALTIMETER', a)
        assert c.wait('DEPTH', lambda m: not m.valid, timeout=2)
    finally:
        proc.stop()
        c.close()
