"""The simulated vehicle's dynamics, through the simulator's own interfaces: thrust
written as DAC voltages (pymodbus), motion read on SIM_TRUTH. The expected values
come from the configured drag and buoyancy (the equations of lib/dynamics)."""
import math

import pytest
from pymodbus.client import ModbusTcpClient

from simrun import Sim, Truth, load_config, output_registers

WARP = 10
# The vehicle's body, set here so the expected speeds do not depend on the shipped configuration.
LINEAR = [8.0, 20.0, 25.0, 2.0]
QUADRATIC = [22.0, 60.0, 70.0, 3.0]
BUOYANCY = 2.0
BAND = 0.25
BODY = ['dynamics.mass=30', 'dynamics.added_mass={3, 15, 18}', 'dynamics.linear_drag={%s}' % ', '.join(map(str, LINEAR)),
        'dynamics.quadratic_drag={%s}' % ', '.join(map(str, QUADRATIC)), 'dynamics.buoyancy=%g' % BUOYANCY,
        'dynamics.surface_band=%g' % BAND]


def terminal(linear, quadratic, force):
    """Speed where linear + quadratic drag equals force."""
    return (-linear + math.sqrt(linear * linear + 4 * quadratic * force)) / (2 * quadratic)


def test_terminal_surge_velocity_where_thrust_equals_drag(bin_path, run_dir, proc_env, lcm_url):
    cfg = load_config(BODY)
    force = 15.0
    want = terminal(LINEAR[0], QUADRATIC[0], force)
    with Sim(bin_path('sim'), run_dir, proc_env, warp=WARP, sets=BODY + ['sim.start_position=[-4,0,-2]']) as sim:
        truth = Truth(lcm_url)
        client = ModbusTcpClient('127.0.0.1', port=sim.modbus_port(), timeout=2)
        assert client.connect()
        regs, _ = output_registers(cfg, [force, 0, 0, 0])
        assert not client.write_registers(0, regs, device_id=1).isError()
        start = truth.wait(lambda m: abs(m.wrench[0] - force) < 0.1, 2)
        assert start is not None
        # Eight time constants (mass / drag slope) later the speed is terminal.
        t = truth.wait(lambda m: m.sim_time > start.sim_time + 8, 15)
        client.close()
        truth.close()
    assert t is not None
    assert t.body_velocity[0] == pytest.approx(want, rel=0.01)
    assert t.body_velocity[1] == pytest.approx(0, abs=0.01)
    assert t.angular_velocity == pytest.approx(0, abs=0.01)
    # heading unchanged, moving along +x
    assert t.velocity[0] == pytest.approx(want, rel=0.01)


def test_vehicle_with_dead_thrusters_rises_at_its_terminal_speed_and_floats(bin_path, run_dir, proc_env, lcm_url):
    want = terminal(LINEAR[2], QUADRATIC[2], BUOYANCY)
    band = BAND
    # No DAC client: every output stays at 0 V.
    with Sim(bin_path('sim'), run_dir, proc_env, warp=20, sets=BODY + ['sim.start_position=[0,0,-3]']) as sim:
        truth = Truth(lcm_url)
        rising = truth.wait(lambda m: m.sim_time > 10, 5)
        assert rising is not None
        assert all(f == 0 for f in rising.thrust)
        assert rising.velocity[2] == pytest.approx(want, rel=0.02)
        top = truth.wait(lambda m: m.sim_time > 10 + 3 / want, 20)
        truth.close()
    assert top is not None
    assert -band < top.position[2] <= band
    assert abs(top.velocity[2]) < 0.01


def test_the_pool_wall_stops_the_vehicle(bin_path, run_dir, proc_env, lcm_url):
    cfg = load_config(BODY)
    # The pool of config/sim.conf ends at x = 20; start 1 m short of it, pushing toward it.
    with Sim(bin_path('sim'), run_dir, proc_env, warp=WARP, sets=BODY + ['sim.start_position=[19,0,-2]']) as sim:
        truth = Truth(lcm_url)
        client = ModbusTcpClient('127.0.0.1', port=sim.modbus_port(), timeout=2)
        assert client.connect()
        regs, _ = output_registers(cfg, [15.0, 0, 0, 0])
        assert not client.write_registers(0, regs, device_id=1).isError()
        start = truth.wait(lambda m: abs(m.wrench[0] - 15.0) < 0.1, 2)
        t = truth.wait(lambda m: m.sim_time > start.sim_time + 6, 10)
        client.close()
        truth.close()
    assert t.position[0] == pytest.approx(20.0)
    assert t.velocity[0] == pytest.approx(0, abs=1e-9)
    assert t.wrench[0] == pytest.approx(15.0, abs=0.1)


def test_a_current_carries_an_unpowered_vehicle_and_the_dvl_sees_it_over_ground(bin_path, run_dir, proc_env, lcm_url):
    """Neutral vehicle, no thrust, water at (0.2, -0.1) m/s: drag on the velocity through the
    water brings it to the water's speed over ground, in the time its mass and drag give."""
    sets = BODY + ['dynamics.buoyancy=0', 'sim.start_position=[-4,0,-2]', 'sim.start_heading=0.7',
                   'sim.current=[0.2, -0.1, 0]']
    with Sim(bin_path('sim'), run_dir, proc_env, warp=20, sets=sets):
        truth = Truth(lcm_url)
        t = truth.wait(lambda m: m.sim_time > 40, 10)
        truth.close()
    assert t is not None
    assert t.velocity[0] == pytest.approx(0.2, abs=0.005) and t.velocity[1] == pytest.approx(-0.1, abs=0.005)
    assert all(f == 0 for f in t.thrust)
    # It drifted with the water, about 40 s at up to 0.22 m/s.
    assert 5.0 < math.hypot(t.position[0] + 4, t.position[1]) < 9.0


def test_thrusters_spin_up_first_order_and_a_dead_band_gives_nothing(bin_path, run_dir, proc_env, lcm_url):
    cfg = load_config(BODY)
    sets = BODY + ['sim.start_position=[-4,0,-2]', 'sim.thruster_tau=0.5', 'sim.thruster_dead_band=0.4']
    with Sim(bin_path('sim'), run_dir, proc_env, warp=5, sets=sets) as sim:
        truth = Truth(lcm_url)
        client = ModbusTcpClient('127.0.0.1', port=sim.modbus_port(), timeout=2)
        assert client.connect()
        # Asked 0.3 N on the first thruster alone (under the dead band): nothing turns.
        regs, forces = output_registers(cfg, [0.3, 0, 0, 0])
        small = [f for f in forces if abs(f) > 1e-6]
        assert small and all(abs(f) < 0.4 for f in small)
        assert not client.write_registers(0, regs, device_id=1).isError()
        assert truth.wait(lambda m: True, 5) is not None
        written = truth.all()[-1].sim_time  # the write was applied by then
        quiet = truth.wait(lambda m: m.sim_time > written + 1.0, 5)
        assert quiet is not None and all(f == 0 for f in quiet.thrust), quiet.thrust
        regs, _ = output_registers(cfg, [15.0, 0, 0, 0])
        assert not client.write_registers(0, regs, device_id=1).isError()
        first = truth.wait(lambda m: abs(m.wrench[0]) > 0.05, 5)
        assert first is not None
        # One time constant after the thrust began to rise: 1 - 1/e of it; five: all of it.
        later = truth.wait(lambda m: m.sim_time >= first.sim_time + 0.5, 5)
        full = truth.wait(lambda m: m.sim_time >= first.sim_time + 2.5, 5)
        client.close()
        truth.close()
    assert later.wrench[0] == pytest.approx(15.0 * (1 - math.exp(-1)), rel=0.08)
    assert full.wrench[0] == pytest.approx(15.0, rel=0.01)
