"""The simulator's DAC module read and written by pymodbus as a Modbus TCP client
(an implementation that is not ours), against docs/protocols/dac.md and SIM_TRUTH."""
import math
import time

import pytest
from pymodbus.client import ModbusTcpClient

from simrun import Sim, Truth, load_config, output_registers


def s16(r):
    return r - 65536 if r >= 32768 else r


@pytest.fixture
def sim_and_client(bin_path, run_dir, proc_env, lcm_url):
    with Sim(bin_path('sim'), run_dir, proc_env, sets=['sim.start_position=[1,1,-2]']) as sim:
        truth = Truth(lcm_url)
        client = ModbusTcpClient('127.0.0.1', port=sim.modbus_port(), timeout=2)
        assert client.connect()
        yield sim, client, truth
        client.close()
        truth.close()


def test_pressure_and_supply_inputs_read_as_the_depth_and_the_bus(sim_and_client):
    sim, client, truth = sim_and_client
    cfg = load_config()
    a, b, channel = cfg['depth.a'], cfg['depth.b'], int(cfg['depth.channel'])
    rr = client.read_input_registers(0, count=17, device_id=1)
    assert not rr.isError(), rr
    t = truth.latest() or truth.wait(lambda m: True, 2)
    volts = s16(rr.registers[channel]) / 1000.0
    assert b * (volts - a) == pytest.approx(-t.position[2], abs=0.05)
    assert rr.registers[16] / 100.0 == pytest.approx(cfg.get('propulsion.supply_voltage', 33), abs=0.5)


def test_outputs_written_become_thrust_in_the_truth(sim_and_client):
    sim, client, truth = sim_and_client
    cfg = load_config()
    regs, force = output_registers(cfg, [6.0, 0, 0, 0])
    assert not client.write_registers(0, regs, device_id=1).isError()
    back = client.read_holding_registers(0, count=8, device_id=1)
    assert back.registers == regs
    t = truth.wait(lambda m: abs(m.wrench[0] - 6.0) < 0.1, 2)
    assert t is not None, 'the truth never showed the surge force written'
    assert t.wrench[1] == pytest.approx(0, abs=0.1) and t.wrench[3] == pytest.approx(0, abs=0.1)
    for i, f in enumerate(force):
        assert t.thrust[i] == pytest.approx(f, abs=0.05)


def test_a_write_takes_effect_when_it_arrived_even_if_the_simulator_was_stalled(sim_and_client):
    """The simulator stopped for 0.4 s (a loaded machine) while the thrusters are set to
    zero: catching up, it applies the write at its arrival (the kernel's receive time),
    not at the end of the stall; before, the vehicle was driven on for the whole stall."""
    import os
    import signal
    import threading
    sim, client, truth = sim_and_client
    cfg = load_config()
    on, _ = output_registers(cfg, [6.0, 0, 0, 0])
    off, _ = output_registers(cfg, [0.0, 0, 0, 0])
    assert not client.write_registers(0, on, device_id=1).isError()
    assert truth.wait(lambda m: abs(m.wrench[0] - 6.0) < 0.1, 2)
    os.kill(sim.proc.pid, signal.SIGSTOP)
    try:
        time.sleep(0.05)
        written = time.time()
        done = []
        t = threading.Thread(target=lambda: done.append(client.write_registers(0, off, device_id=1)))
        t.start()
        time.sleep(0.4)
    finally:
        os.kill(sim.proc.pid, signal.SIGCONT)
    t.join(3)
    assert done and not done[0].isError()
    time.sleep(0.3)
    # SIM_TRUTH carries the world's time (clock time: the wall clock here, warp 1).
    during = [m for m in truth.all() if written * 1e6 + 50_000 <= m.utime <= written * 1e6 + 350_000]
    assert len(during) >= 10, len(during)
    assert all(abs(m.wrench[0]) < 0.1 for m in during), [round(m.wrench[0], 2) for m in during]


def test_a_dropper_pulse_drops_one_marker_that_lands_on_the_floor(sim_and_client):
    sim, client, truth = sim_and_client
    out = int(load_config().get('dropper.output', 0))
    before = truth.wait(lambda m: True, 2)
    assert before.n_markers == 0
    assert not client.write_coil(out, True, device_id=1).isError()
    assert client.read_coils(out, count=1, device_id=1).bits[0]
    time.sleep(0.25)
    assert not client.write_coil(out, False, device_id=1).isError()
    t = truth.wait(lambda m: m.n_markers == 1, 2)
    assert t is not None and t.markers_left == before.markers_left - 1
    # Released under the vehicle, it sinks about 2.6 m at 0.5 m/s.
    landed = truth.wait(lambda m: m.n_markers == 1 and list(m.marker_landed)[0], 10)
    assert landed is not None, 'the marker never reached the floor'
    assert landed.marker_z[0] == pytest.approx(-4.58)
    assert math.hypot(landed.marker_x[0] - 1, landed.marker_y[0] - 1) < 0.3
    assert landed.n_markers == 1


def test_requests_outside_the_map_are_refused_and_the_server_goes_on(sim_and_client):
    sim, client, truth = sim_and_client
    rr = client.read_input_registers(40, count=4, device_id=1)
    assert rr.isError() and rr.exception_code == 2
    assert not client.read_input_registers(0, count=17, device_id=1).isError()
    # A second client at the same time, and one that connects and vanishes.
    other = ModbusTcpClient('127.0.0.1', port=sim.modbus_port(), timeout=2)
    assert other.connect()
    other.close()
    assert not client.read_holding_registers(0, count=8, device_id=1).isError()
