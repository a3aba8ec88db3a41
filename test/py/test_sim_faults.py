"""The simulator's fault injection on SIM_FAULT (docs/simulator.md, "Fault injection"),
seen from a device's side: the Modbus server gone and back on its port, a garbage burst
and a truncated record between the altimeter's lines, its line closed and reopened
behind the same link."""
import errno
import os
import re
import socket
import time

import lcm

import auv
from simrun import Sim, open_raw, read_for

WARP = 5
LINE = re.compile(rb'\d{3}\.\d{3}m\r\n')


def inject(lcm_url, fault, device='', duration=0.0, nbytes=0):
    m = auv.sim_fault_t()
    m.utime, m.fault, m.device, m.duration, m.bytes = int(time.time() * 1e6), fault, device, duration, nbytes
    lc = lcm.LCM(lcm_url)
    lc.publish('SIM_FAULT', m.encode())


def connects(port):
    try:
        socket.create_connection(('127.0.0.1', port), timeout=1).close()
        return True
    except ConnectionRefusedError:
        return False


def test_dac_down_then_back_on_the_same_port(bin_path, run_dir, proc_env, lcm_url):
    with Sim(bin_path('sim'), run_dir, proc_env, warp=WARP) as sim:
        port = sim.modbus_port()
        client = socket.create_connection(('127.0.0.1', port), timeout=2)
        # 2 s of wall time at warp 5: room for a loaded machine between the drop and the check.
        inject(lcm_url, 'dac_down', 'dac', duration=10.0)
        # The connected client is dropped, and nobody else gets in.
        client.settimeout(2)
        try:
            assert client.recv(16) == b''
        except ConnectionResetError:
            pass
        assert not connects(port)
        deadline = time.monotonic() + 4
        while not connects(port):
            assert time.monotonic() < deadline, 'the Modbus server did not come back on %d' % port
            time.sleep(0.05)
        assert time.monotonic() - (deadline - 4) > 1.0  # not before its time
        events = (run_dir / 'events.log').read_text()
        assert 'fault: dac_down dac (10.000 s' in events
        assert 'fault over: Modbus server back on tcp://127.0.0.1:%d' % port in events


def altimeter_bytes(sim, seconds, during=None):
    fd = open_raw(sim.devices['altimeter.device'])
    try:
        read_for(fd, 0.3)  # what queued before
        if during:
            during()
        return read_for(fd, seconds)
    finally:
        os.close(fd)


def test_garbage_burst_between_lines(bin_path, run_dir, proc_env, lcm_url):
    with Sim(bin_path('sim'), run_dir, proc_env, warp=WARP) as sim:
        data = altimeter_bytes(sim, 0.6, lambda: inject(lcm_url, 'garbage', 'altimeter', nbytes=777))
    lines = LINE.findall(data)
    rest = LINE.sub(b'', data)
    # The burst whole, between whole lines (a line cut by the start of the read aside).
    assert len(lines) > 10
    assert 777 <= len(rest) <= 777 + 10, len(rest)


def test_truncated_line(bin_path, run_dir, proc_env, lcm_url):
    with Sim(bin_path('sim'), run_dir, proc_env, warp=WARP) as sim:
        data = altimeter_bytes(sim, 0.6, lambda: inject(lcm_url, 'truncate', 'altimeter'))
    rest = LINE.sub(b'', data)
    # One line of ten bytes sent as its first five, then the lines go on.
    assert 5 <= len(rest) <= 5 + 10, rest
    assert re.search(rb'\d{3}\.\d\d{3}\.\d{3}m\r\n', data), data


def test_line_closed_and_reopened_behind_the_same_link(bin_path, run_dir, proc_env, lcm_url):
    with Sim(bin_path('sim'), run_dir, proc_env, warp=WARP) as sim:
        link = sim.devices['altimeter.device']
        fd = open_raw(link)
        try:
            read_for(fd, 0.2)
            inject(lcm_url, 'close', 'altimeter', duration=5.0)
            # The reader sees the line go (EIO on a pty whose master closed, or end of file).
            deadline = time.monotonic() + 2
            gone = False
            while not gone and time.monotonic() < deadline:
                try:
                    gone = os.read(fd, 4096) == b''
                except BlockingIOError:
                    time.sleep(0.01)
                except OSError as e:
                    assert e.errno == errno.EIO
                    gone = True
            assert gone
        finally:
            os.close(fd)
        deadline = time.monotonic() + 3
        while 'fault over: altimeter line reopened' not in (run_dir / 'events.log').read_text():
            assert time.monotonic() < deadline
            time.sleep(0.05)
        # The same path leads to the new line, and it streams again.
        fd = open_raw(link)
        try:
            assert len(LINE.findall(read_for(fd, 0.5))) > 5
        finally:
            os.close(fd)
    assert not (run_dir / 'sim-devices.conf').exists()  # a clean exit still removes it
