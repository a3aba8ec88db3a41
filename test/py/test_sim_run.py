"""auv-sim as a process: where it says its devices are, two at once, a bad configuration."""
import os
import subprocess

import pytest
from pymodbus.client import ModbusTcpClient

from simrun import SIM_CONF, Sim, open_raw, read_for, write_run_conf


def test_devices_file_and_links_name_live_devices_and_go_away_on_exit(bin_path, run_dir, proc_env):
    sim = Sim(bin_path('sim'), run_dir, proc_env)
    try:
        d = sim.devices
        assert set(d) == {'dvl.device', 'altimeter.device', 'acoustics.device', 'dac.device'}
        for name in ('dvl', 'altimeter', 'acoustics'):
            # The file names the stable links, which point at the pseudo-terminals.
            link = run_dir / 'dev' / name
            assert d[name + '.device'] == str(link)
            assert os.path.realpath(link).startswith('/dev/pts/')
        # The configuration language reads it: the supervisor includes it after the chosen file.
        run_conf = write_run_conf(run_dir)
        dump = subprocess.run([bin_path('config'), str(run_conf), '--dump'], capture_output=True, text=True)
        assert dump.returncode == 0, dump.stderr
        assert 'dvl.device = "%s"' % d['dvl.device'] in dump.stdout
        assert 'dac.device = "%s"' % d['dac.device'] in dump.stdout
        fd = open_raw(d['altimeter.device'])
        try:
            assert read_for(fd, 0.5).endswith(b'm\r\n')
        finally:
            os.close(fd)
    finally:
        assert sim.stop() == 0
    assert not (run_dir / 'sim-devices.conf').exists()
    assert not (run_dir / 'dev' / 'dvl').exists()


def test_two_simulators_run_side_by_side(bin_path, tmp_path, proc_env):
    a_dir, b_dir = tmp_path / 'a', tmp_path / 'b'
    a_dir.mkdir()
    b_dir.mkdir()
    with Sim(bin_path('sim'), a_dir, dict(proc_env, AUV_RUN_DIR=str(a_dir))) as a, \
            Sim(bin_path('sim'), b_dir, dict(proc_env, AUV_RUN_DIR=str(b_dir)), sets=['sim.start_position=[1,1,-3]']) as b:
        assert a.modbus_port() != b.modbus_port()
        ptys = [os.path.realpath(sim.devices[k]) for sim in (a, b) for k in ('dvl.device', 'altimeter.device')]
        assert len(set(ptys)) == 4
        depths = []
        for sim in (a, b):
            c = ModbusTcpClient('127.0.0.1', port=sim.modbus_port(), timeout=2)
            assert c.connect()
            r = c.read_input_registers(13, count=1, device_id=1)
            c.close()
            assert not r.isError()
            depths.append(r.registers[0])
        # Each server serves its own vehicle: b starts 3 m deep, a near the surface.
        assert depths[1] > depths[0] + 400


def test_a_bad_configuration_stops_it_with_the_key_named(bin_path, run_dir, proc_env):
    res = subprocess.run([bin_path('sim'), '--config', str(SIM_CONF), '--set', 'sim.dvl_rate="fast"'],
                         env=proc_env, capture_output=True, text=True, timeout=20)
    assert res.returncode == 78
    assert 'sim.dvl_rate' in res.stderr
    res = subprocess.run([bin_path('sim'), '--config', str(SIM_CONF), '--set', 'pool.bins={[100, 0, 0]}'],
                         env=proc_env, capture_output=True, text=True, timeout=20)
    assert res.returncode == 78
    assert 'pool.bins' in res.stderr and 'outside the pool' in res.stderr
    assert not (run_dir / 'sim-devices.conf').exists()


def test_garbage_on_its_lines_and_its_port_does_not_stop_it(bin_path, run_dir, proc_env):
    import random
    import socket
    rng = random.Random(6)
    with Sim(bin_path('sim'), run_dir, proc_env) as sim:
        fd = open_raw(sim.devices['dvl.device'])
        try:
            os.write(fd, bytes(rng.randrange(256) for _ in range(5000)) + b'\r\n' + b'X' * 300 + b'\r')
            for _ in range(3):
                s = socket.create_connection(('127.0.0.1', sim.modbus_port()))
                s.sendall(bytes(rng.randrange(256) for _ in range(2000)))
                s.close()
            half = socket.create_connection(('127.0.0.1', sim.modbus_port()))
            half.sendall(b'\x00\x01\x00\x00\x00\x06')  # half a request, then silence
            c = ModbusTcpClient('127.0.0.1', port=sim.modbus_port(), timeout=2)
            assert c.connect()
            assert not c.read_input_registers(0, count=17, device_id=1).isError()
            c.close()
            half.close()
            os.write(fd, b'CS\r')
            assert b'\x7f\x7f' in read_for(fd, 0.6)
        finally:
            os.close(fd)
        assert sim.proc.poll() is None


def test_the_same_seed_gives_the_same_noise(bin_path, tmp_path, proc_env):
    import json

    def digest(seed):
        d = tmp_path / ('run%d-%d' % (seed, len(list(tmp_path.iterdir()))))
        d.mkdir()
        res = subprocess.run([bin_path('sim'), '--config', str(SIM_CONF), '--set', 'sim.seed=%d' % seed,
                              '--set', 'sim.start_velocity=[0.3,0.1,0]', '--free-run', '120'],
                             env=dict(proc_env, AUV_RUN_DIR=str(d)), capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, res.stderr
        out = json.loads(res.stdout.splitlines()[-1])
        assert out['dvl_ensembles'] == 961
        return out['digest']

    first = digest(3)
    assert digest(3) == first
    assert digest(4) != first


def test_a_restarted_simulator_keeps_its_port_and_its_device_names(bin_path, run_dir, proc_env):
    import signal
    first = Sim(bin_path('sim'), run_dir, proc_env)
    port, link = first.modbus_port(), first.devices['dvl.device']
    first.proc.send_signal(signal.SIGKILL)  # a crash: nothing is cleaned up
    first.proc.wait()
    first.out.close()
    assert (run_dir / 'sim-devices.conf').exists()
    with Sim(bin_path('sim'), run_dir, proc_env) as second:
        assert second.modbus_port() == port
        assert second.devices['dvl.device'] == link
        c = ModbusTcpClient('127.0.0.1', port=port, timeout=2)
        assert c.connect()
        assert not c.read_input_registers(0, count=17, device_id=1).isError()
        c.close()
        fd = open_raw(link)
        try:
            os.write(fd, b'CS\r')
            assert b'\x7f\x7f' in read_for(fd, 0.6)
        finally:
            os.close(fd)
