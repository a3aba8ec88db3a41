"""auv-dac against an independent Modbus peer (pymodbus): registers checked from the peer's
side, the peer stopped and restarted mid-run, zero on stale commands, on SIGTERM and after a
reconnection, analog inputs on DAC_IN, the dropper."""
import os
import time

import pytest

from auv import dac_in_t, dropper_t, heartbeat_t, thrust_t
from bus import Bus
from dacpeer import Peer, SerialLink, free_port, outputs, signed
from sensorkit import LoggedProcess

CONF = '''
dac {
device = "%s";
slave = 1;
read_rate = 25;
stale_timeout = 0.5;
retry_min = 0.1;
retry_max = 0.4;
}
dropper {
output = 0;
pulse = 0.25;
markers = 2;
}
'''


def thrust(volts, channels=(2, 3, 0, 1)):
    m = thrust_t()
    m.utime = int(time.time() * 1e6)
    m.n = len(volts)
    m.force = [0.0] * m.n
    m.voltage = list(volts)
    m.channel = list(channels)
    m.saturated = [False] * m.n
    m.scale = 1.0
    m.wrench = [0.0] * 4
    m.reason = ''
    return m


def drop(seq):
    m = dropper_t()
    m.utime = int(time.time() * 1e6)
    m.sequence = seq
    m.reason = ''
    return m


class Dac(LoggedProcess):
    def __init__(self, bin_path, run_dir, env, device, lcm_url):
        super().__init__(bin_path, 'dac', CONF % device, run_dir, env, lcm_url)
        self.run_dir = run_dir

    def wait_log(self, text, timeout=2.0):
        """True once text is in the process's output (it logs after it acts)."""
        end = time.monotonic() + timeout
        while text not in self.log():
            if time.monotonic() > end:
                return False
            time.sleep(0.02)
        return True


@pytest.fixture
def bus(lcm_url):
    b = Bus(lcm_url, {'DAC_IN': dac_in_t, 'DROPPER_STATUS': dropper_t, 'HEARTBEAT': heartbeat_t})
    yield b
    b.close()


@pytest.fixture
def tcp_setup(bin_path, run_dir, proc_env, lcm_url, bus):
    port = free_port()
    peer = Peer(tcp_port=port, ai=[(13, 0.812), (2, -1.5)], supply=33.07)
    dac = Dac(bin_path, run_dir, proc_env, 'tcp://127.0.0.1:%d' % port, lcm_url)
    state = {'peer': peer, 'port': port}
    yield dac, state
    dac.stop()
    state['peer'].stop()


def all_zero(w):
    return w['fc'] == 16 and all(v == 0 for v in w['values'])


def test_zeroes_on_connect_then_writes_commands(tcp_setup, bus):
    dac, st = tcp_setup
    peer = st['peer']
    first = peer.wait_write(lambda w: w['fc'] == 16, timeout=5)
    assert first is not None, dac.log()
    assert first['address'] == 0 and len(first['values']) == 8 and all_zero(first)
    # Every coil switched off at connection.
    assert peer.wait_write(lambda w: w['fc'] == 5 and w['address'] == 7, timeout=2) is not None
    n = len(peer.writes())
    bus.publish('THRUST', thrust([1.0, -2.0, 0.5, 3.25]))
    w = peer.wait_write(lambda w: w['fc'] == 16 and not all_zero(w), start=n)
    assert w is not None, dac.log()
    # Thruster i's voltage on its channel, the unused outputs at zero (1 mV a count, int16).
    assert outputs(w) == [0.5, 3.25, 1.0, -2.0, 0, 0, 0, 0]
    # Out-of-range and NaN voltages never reach the module as such.
    n = len(peer.writes())
    bus.publish('THRUST', thrust([float('nan'), 99.0, -99.0, 0.001]))
    w = peer.wait_write(lambda w: w['fc'] == 16, start=n)
    assert outputs(w) == [-10.0, 0.001, 0.0, 10.0, 0, 0, 0, 0]


def test_bad_channel_is_reported_and_the_rest_written(tcp_setup, bus):
    dac, st = tcp_setup
    peer = st['peer']
    assert peer.wait_write(all_zero, timeout=5) is not None
    n = len(peer.writes())
    bus.publish('THRUST', thrust([1.0, 2.0], channels=(99, 4)))
    w = peer.wait_write(lambda w: w['fc'] == 16, start=n)
    assert outputs(w) == [0, 0, 0, 0, 2.0, 0, 0, 0]
    assert dac.wait_log('channel 99'), dac.log()
    assert dac.proc.poll() is None


def test_analog_inputs_published(tcp_setup, bus):
    dac, st = tcp_setup
    got = bus.wait('DAC_IN', lambda m: m.connected, timeout=5)
    assert got is not None, dac.log()
    start = bus.count('DAC_IN')
    time.sleep(2.0)
    msgs = [m for m in bus.all('DAC_IN')[start:] if m.connected]
    m = msgs[-1]
    assert m.n == 16
    assert abs(m.volts[13] - 0.812) < 1e-9
    assert abs(m.volts[2] + 1.5) < 1e-9
    assert abs(m.supply_voltage - 33.07) < 1e-9
    # Read at 20 Hz or more: 25 Hz configured, so at least 40 in 2 s with margin for start.
    assert len(msgs) >= 40


def test_zero_on_stale_commands(tcp_setup, bus):
    dac, st = tcp_setup
    peer = st['peer']
    assert peer.wait_write(all_zero, timeout=5) is not None
    for _ in range(10):
        bus.publish('THRUST', thrust([1.0, 1.0, 1.0, 1.0]))
        time.sleep(0.05)
    live = peer.wait_write(lambda w: w['fc'] == 16 and not all_zero(w))
    n = len(peer.writes())
    last = peer.writes(16)[-1]
    zero = peer.wait_write(all_zero, timeout=3, start=n)
    assert zero is not None, dac.log()
    waited = zero['t'] - last['t']
    # No fresh THRUST for 0.5 s: zero, checked at the 25 Hz read tick.
    assert 0.45 <= waited <= 0.65, waited
    assert live is not None
    assert dac.wait_log('no fresh thrust command'), dac.log()


def test_peer_restart_reconnects_and_zeroes(tcp_setup, bus):
    dac, st = tcp_setup
    peer = st['peer']
    assert peer.wait_write(all_zero, timeout=5) is not None
    bus.publish('THRUST', thrust([2.0, 2.0, 2.0, 2.0]))
    assert peer.wait_write(lambda w: w['fc'] == 16 and not all_zero(w)) is not None

    peer.stop()  # the module goes away mid-run
    for _ in range(10):
        bus.publish('THRUST', thrust([2.0, 2.0, 2.0, 2.0]))
        time.sleep(0.05)
    lost = bus.wait('DAC_IN', lambda m: not m.connected, timeout=3)
    assert lost is not None and lost[1].n == 0
    hb = bus.wait('HEARTBEAT', lambda m: m.name == 'dac' and m.status == 'reconnecting', timeout=3)
    assert hb is not None

    peer2 = Peer(tcp_port=st['port'], ai=[(13, 1.0)])
    st['peer'] = peer2
    # Back: the first thing the new peer sees is every output at zero, before any command.
    first = peer2.wait_write(lambda w: w['fc'] == 16, timeout=5)
    assert first is not None, dac.log()
    assert all_zero(first)
    got = bus.wait('DAC_IN', lambda m: m.connected and m.n == 16 and abs(m.volts[13] - 1.0) < 1e-9, timeout=3)
    assert got is not None
    n = len(peer2.writes())
    bus.publish('THRUST', thrust([0.25, 0, 0, 0]))
    w = peer2.wait_write(lambda w: w['fc'] == 16 and not all_zero(w), start=n)
    assert w is not None and outputs(w)[2] == 0.25
    assert dac.wait_log('reconnecting')
    # One error for the outage; the retries are counted, not logged as errors again.
    assert dac.log().count('failed') == 1, dac.log()
    assert max(m.counters[list(m.counter_names).index('link_errors')] for m in bus.all('HEARTBEAT')
               if m.name == 'dac') >= 1
    # Its own log (every level) has both connections.
    assert (dac.run_dir / 'dac.log').read_text().count('connected, slave 1') >= 2


def test_zero_on_sigterm(tcp_setup, bus):
    dac, st = tcp_setup
    peer = st['peer']
    assert peer.wait_write(all_zero, timeout=5) is not None
    bus.publish('THRUST', thrust([3.0, -3.0, 3.0, -3.0]))
    assert peer.wait_write(lambda w: w['fc'] == 16 and not all_zero(w)) is not None
    n = len(peer.writes())
    assert dac.stop() == 0
    # The last write left before the process exited; the peer may still be reading it.
    assert peer.wait_write(all_zero, start=n) is not None, peer.writes()[n:]
    regs = [w for w in peer.writes(16)]
    assert all_zero(regs[-1])


def test_dropper_pulses_and_counts(tcp_setup, bus):
    dac, st = tcp_setup
    peer = st['peer']
    ready = bus.wait('DROPPER_STATUS', lambda m: m.sequence == 0, timeout=5)
    assert ready is not None and ready[1].markers_left == 2
    assert peer.wait_write(lambda w: w['fc'] == 5 and w['address'] == 7, timeout=3) is not None
    n = len(peer.writes())

    bus.publish('DROPPER', drop(1))
    bus.publish('DROPPER', drop(2))  # while the first pulse is on
    a1 = bus.wait('DROPPER_STATUS', lambda m: m.sequence == 1)[1]
    a2 = bus.wait('DROPPER_STATUS', lambda m: m.sequence == 2)[1]
    assert a1.accepted and a1.markers_left == 1
    assert not a2.accepted and 'pulse' in a2.reason and a2.markers_left == 1
    on = peer.wait_write(lambda w: w['fc'] == 5 and w['address'] == 0 and w['values'] == [1], start=n)
    off = peer.wait_write(lambda w: w['fc'] == 5 and w['address'] == 0 and w['values'] == [0], start=n)
    assert on and off
    assert 0.22 <= off['t'] - on['t'] <= 0.4

    bus.publish('DROPPER', drop(3))
    a3 = bus.wait('DROPPER_STATUS', lambda m: m.sequence == 3)[1]
    assert a3.accepted and a3.markers_left == 0
    time.sleep(0.4)
    bus.publish('DROPPER', drop(4))
    a4 = bus.wait('DROPPER_STATUS', lambda m: m.sequence == 4)[1]
    assert not a4.accepted and a4.reason == 'no markers left' and a4.markers_left == 0
    assert dac.wait_log('no markers left'), dac.log()
    ons = [w for w in peer.writes(5) if w['address'] == 0 and w['values'] == [1]]
    assert len(ons) == 2  # one pulse per accepted marker


def test_rtu_over_a_serial_line(bin_path, run_dir, proc_env, lcm_url, bus):
    link = SerialLink()
    peer = Peer(rtu=link.a, ai=[(13, 0.6)], supply=30.0)
    dac = Dac(bin_path, run_dir, proc_env, 'rtu:%s:115200:8N1' % link.b, lcm_url)
    try:
        first = peer.wait_write(lambda w: w['fc'] == 16, timeout=5)
        assert first is not None and all_zero(first), dac.log()
        n = len(peer.writes())
        bus.publish('THRUST', thrust([-1.25, 0.0, 4.0, 0.0]))
        w = peer.wait_write(lambda w: w['fc'] == 16 and not all_zero(w), start=n)
        assert w is not None, dac.log()
        assert outputs(w) == [4.0, 0.0, -1.25, 0.0, 0, 0, 0, 0]
        got = bus.wait('DAC_IN', lambda m: m.connected, timeout=3)
        assert got is not None
        assert abs(got[1].volts[13] - 0.6) < 1e-9 and abs(got[1].supply_voltage - 30.0) < 1e-9
    finally:
        assert dac.stop() == 0
        peer.stop()
        link.close()


def test_bad_device_address_is_a_configuration_error(bin_path, run_dir, proc_env, lcm_url):
    dac = Dac(bin_path, run_dir, proc_env, 'udp://127.0.0.1:1', lcm_url)
    rc = dac.proc.wait(5)
    assert rc == 78
    assert 'dac.device' in dac.log() and 'tcp://HOST:PORT' in dac.log()


@pytest.mark.parametrize('plugged', [False, True])
def test_kill_interlock_holds_the_outputs_at_zero_while_thrust_keeps_coming(plugged, bin_path, run_dir, proc_env,
                                                                             lcm_url, bus):
    """The independent peer serves DI0 (the kill switch, pulled at 0 as config/vehicle.conf
    wires it): pulled, every analog output write is 0 V however many THRUST messages ask for
    more; plugged in, the same commands reach the outputs (so the test can tell)."""
    port = free_port()
    peer = Peer(tcp_port=port, di=1 if plugged else 0)
    dac = Dac(bin_path, run_dir, proc_env, 'tcp://127.0.0.1:%d' % port, lcm_url)
    try:
        _, st = bus.wait('DAC_IN', lambda m: m.connected, timeout=10)
        assert st.digital_in & 1 == int(plugged)
        n = len(peer.writes())
        for _ in range(40):
            bus.publish('THRUST', thrust([1.0, -2.0, 0.5, 3.25]))
            time.sleep(0.025)
        writes = [w for w in peer.writes()[n:] if w['fc'] == 16]
        assert len(writes) >= 20, dac.log()
        if plugged:
            assert outputs(writes[-1]) == [0.5, 3.25, 1.0, -2.0, 0, 0, 0, 0]
        else:
            assert all(all_zero(w) for w in writes), [outputs(w) for w in writes if not all_zero(w)][:3]
            holds = lambda m: m.counters[list(m.counter_names).index('kill_holds')]  # noqa: E731
            got = bus.wait('HEARTBEAT', lambda m: m.name == 'dac' and 'kill_holds' in m.counter_names and
                           holds(m) >= 20, timeout=5)
            assert got is not None, dac.log()
    finally:
        dac.stop()
        peer.stop()
