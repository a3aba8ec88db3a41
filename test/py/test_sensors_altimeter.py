"""auv-altimeter driven through a pseudo-terminal by a test writer; ALTIMETER decoded
with the Python lcm module."""
from pathlib import Path

import pytest

from auv import altitude_t, heartbeat_t, log_entry_t
from sensorkit import collector_fixture, counters, start_on_device

DATA = Path(__file__).resolve().parents[2] / 'data' / 'altimeter'


def conf(device, window=3):
    return 'altimeter {\ndevice = "%s";\nwindow = %d;\nmax_range = 30;\nmin_range = 0.1;\n}\n' % (device, window)


bus = collector_fixture({'ALTIMETER': altitude_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})


def test_pa500_window_no_echo_range_and_nmea(bin_path, run_dir, proc_env, lcm_url, bus):
    dev, proc = start_on_device(bus, bin_path, 'altimeter', conf, run_dir, proc_env, lcm_url, 'alt')
    try:
        lines = (b'\xff\x00\x01'           # noise before
                 b'002.000m\r\n002.200m\r\n'
                 b'040.000m\r\n'           # out of range (max 30): reported, not in the window
                 b'029.000m\r\n'           # a spike the window of 3 rejects
                 b'002.100m\r\n'
                 b'000.000m\r\n'           # no echo
                 b'$SDDBT,7.9,f,2.4,M,1.3,F*0D\r\n'   # bad checksum (0C)
                 b'$ECGLL,5119.881,N,00125.169,E,164326,A,D*52\r\n'  # another sentence: ignored
                 b'\x80junk\x81\r\n'       # not a record
                 b'$SDDPT,2.5,0.3*53\r\n'
                 b'\x01\x02')              # noise after
        dev.write(lines, chunk=1)
        got = bus.wait('ALTIMETER', count=7, timeout=5)
        assert [m.status for m in got] == [0, 0, altitude_t.STATUS_OUT_OF_RANGE, 0, 0, altitude_t.STATUS_NO_ECHO, 0]
        assert [m.raw for m in got] == [2.0, 2.2, 40.0, 29.0, 2.1, 0.0, 2.5]
        ok = [m.altitude for m in got if m.status == 0]
        assert ok == [2.0, pytest.approx(2.1), 2.2, 2.2, 2.5]  # medians of the last 3: 29 never comes through
        assert got[2].altitude == 0.0 and got[5].altitude == 0.0  # never published as altitude
        assert got[-1].format == altitude_t.FORMAT_NMEA_DPT and got[0].format == altitude_t.FORMAT_PA500
        hb = bus.wait('HEARTBEAT', lambda h: h.name == 'altimeter' and counters(h).get('bad_checksums') == 1, timeout=3)
        assert hb
        c = counters(hb[-1])
        assert c['other_sentences'] == 1 and c['no_echo'] == 1 and c['out_of_range'] == 1
        assert bus.wait('ERROR', lambda e: e.where == dev.path, timeout=3)
    finally:
        assert proc.stop() == 0
        dev.close()


def test_sounder_capture_through_pty(bin_path, run_dir, proc_env, lcm_url, bus):
    """The real capture, written as a sounder would: every DBT reading published."""
    dev, proc = start_on_device(bus, bin_path, 'altimeter', lambda path: conf(path, window=1), run_dir, proc_env,
                                lcm_url, 'alt')
    try:
        text = (DATA / 'sounder.log').read_bytes()
        dev.write(text, chunk=512, pause=0.01)
        want = [float(l.split(b',')[3]) for l in text.splitlines() if l.startswith(b'$SDDBT')]
        got = bus.wait('ALTIMETER', count=len(want), timeout=10)
        assert [m.altitude for m in got] == want
        assert all(m.format == altitude_t.FORMAT_NMEA_DBT for m in got)
    finally:
        proc.stop()
        dev.close()
