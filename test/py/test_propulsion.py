"""auv-propulsion as a process: THRUST from STATE and WAYPOINT, its rates, and the failsafe
timings measured (stale state, the request's source stopping or going silent, max depth)."""
import math
import time

import pytest

from auv import heartbeat_t, log_entry_t, thrust_t, vehicle_state_t, waypoint_t
from bus import Bus
from sensorkit import LoggedProcess

CONF = '''
propulsion {
check_supply_period = 1000000;
supply_voltage = 16;
channels = { 2, 3, 0, 1 };
inversions = { 0, 0, 0, 1 };
no_dac = 0;
max_forward_thrust = 10*NEWTONS_PER_POUND;
max_reverse_thrust = -4*NEWTONS_PER_POUND;
long_distance = 1.5;
short_distance = 0.5;
big_turn = 3.149;
kp_heading = 1;
kp_depth = 4;
thruster_positions = {[-0.3, 0.2, 0], [-0.3, -0.2, 0], [0, 0, 0], [0.1, 0, 0]};
thruster_directions = {[1, 0, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0]};
thrust_model = {0, 0.16966, -0.001414, -6.6346e-06};
voltage_range = {-5, 5};
max_depth = 4;
%s
}
'''


def now_us():
    # The clock library of a process started alone runs on the wall clock at warp 1.
    return int(time.time() * 1e6)


def state(x=0.0, y=0.0, z=-1.0, heading=0.0):
    s = vehicle_state_t()
    s.utime = now_us()
    s.position = [x, y, z]
    s.velocity = [0.0, 0.0, 0.0]
    s.heading = heading
    s.depth = -z
    s.position_valid = s.velocity_valid = s.heading_valid = s.depth_valid = True
    return s


def waypoint(pos, heading, source='tester', seq=1, mode=waypoint_t.MODE_WAYPOINT):
    w = waypoint_t()
    w.utime = now_us()
    w.mode = mode
    w.position = list(pos)
    w.heading = heading
    w.source = source
    w.sequence = seq
    return w


def heartbeat(name='tester', st=heartbeat_t.STATE_OK):
    h = heartbeat_t()
    h.utime = now_us()
    h.name = name
    h.pid = 1
    h.state = st
    h.status = 'ok'
    return h


class Propulsion(LoggedProcess):
    def __init__(self, bin_path, run_dir, env, lcm_url, extra=''):
        super().__init__(bin_path, 'propulsion', CONF % extra, run_dir, env, lcm_url)


@pytest.fixture
def bus(lcm_url):
    b = Bus(lcm_url, {'THRUST': thrust_t})
    yield b
    b.close()


@pytest.fixture
def prop(bin_path, run_dir, proc_env, lcm_url, bus):
    p = Propulsion(bin_path, run_dir, proc_env, lcm_url)
    assert bus.wait('THRUST', timeout=5) is not None, p.log()  # the timer runs before any state
    yield p
    p.stop()


def zero(m):
    return all(f == 0 for f in m.force) and all(abs(v) < 1e-12 for v in m.voltage)


def test_waiting_for_the_first_state_is_no_error_until_its_limit(bin_path, run_dir, proc_env, lcm_url):
    """Before the first STATE the thrusters are zero: an event while the navigation comes up,
    a failsafe warning on ERROR once first_state_timeout has passed with no state."""
    b = Bus(lcm_url, {'THRUST': thrust_t, 'ERROR': log_entry_t})
    p = Propulsion(bin_path, run_dir, proc_env, lcm_url, extra='first_state_timeout = 1.5;')
    try:
        _, first = b.wait('THRUST', timeout=5)
        assert first.reason == 'waiting for the first vehicle state' and zero(first), first.reason
        _, late = b.wait('THRUST', lambda m: m.reason.startswith('no vehicle state yet'), timeout=10)
        assert zero(late) and 'limit 1.5 s' in late.reason
        # The THRUST messages' own times: the wait lasted its limit, not less.
        assert late.utime - first.utime >= 1.3e6, (late.utime - first.utime)
        assert b.wait('ERROR', lambda m: 'no vehicle state yet' in m.message, timeout=5) is not None
        # Nothing was reported while it was only waiting.
        assert not [m for m in b.all('ERROR') if 'waiting for the first' in m.message]
        assert 'waiting for the first vehicle state' in (run_dir / 'events.log').read_text()
    finally:
        p.stop()
        b.close()


def test_idle_then_waypoint(prop, bus):
    n = bus.count('THRUST')
    s = state()
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    assert m.reason == 'idle' and zero(m) and m.n == 4 and list(m.channel) == [2, 3, 0, 1]

    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    time.sleep(0.1)
    n = bus.count('THRUST')
    s = state()
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    assert m.mode == waypoint_t.MODE_WAYPOINT and m.reason == ''
    # Straight ahead, at rest: both aft thrusters push forward equally, nothing else.
    assert m.force[0] > 1 and abs(m.force[0] - m.force[1]) < 1e-9
    assert abs(m.force[3]) < 1e-9
    assert m.voltage[0] > 0
    assert m.wrench[0] > 0 and abs(m.wrench[1]) < 1e-9 and abs(m.wrench[3]) < 1e-9
    # Every voltage inside the controllers' range.
    assert all(-5 <= v <= 5 for v in m.voltage)


def test_recomputed_on_every_state_and_on_the_timer(prop, bus):
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([0, 5, -1], math.pi / 2))
    sent = []
    for i in range(50):
        s = state(x=0.01 * i)
        sent.append(s.utime)
        bus.publish('STATE', s)
        time.sleep(0.002)
    time.sleep(0.2)
    answered = {m.state_utime for m in bus.all('THRUST')}
    assert all(u in answered for u in sent)
    # No state for a second: the timer alone, at 25 Hz configured.
    n = bus.count('THRUST')
    time.sleep(1.0)
    assert bus.count('THRUST') - n >= 20


def feed_states(bus, seconds, period=0.05, **kw):
    """States for a while; returns the last one sent."""
    end = time.monotonic() + seconds
    last = None
    while time.monotonic() < end:
        last = state(**kw)
        bus.publish('STATE', last)
        time.sleep(period)
    return last


def test_stale_state_zeroes_within_limit(prop, bus):
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    last_state = feed_states(bus, 0.5)
    last = bus.timed('THRUST')[-1][0]  # about when the last state was answered (for the window below)
    # The states stop: zero once the last is 0.5 s old, within 0.25 s of that. Message time:
    # the THRUST's utime (when propulsion decided) against the last state's.
    got = bus.wait('THRUST', lambda m: m.reason.startswith('stale state'), timeout=3)
    assert got is not None, prop.log()
    t, m = got
    assert zero(m)
    waited = (m.utime - last_state.utime) / 1e6
    print('stale state: thrusters zero %.3f s after the last state' % waited)
    assert 0.5 <= waited <= 0.75
    # Everything before was following the waypoint.
    before = [m for tt, m in bus.timed('THRUST') if last - 0.3 < tt < last + 0.4]
    assert any(not zero(m) for m in before)
    end = time.monotonic() + 2
    while 'stale state' not in prop.log() and time.monotonic() < end:
        time.sleep(0.02)
    assert 'stale state' in prop.log()
    # Logged once for the cause, not at every computation while it lasts.
    time.sleep(0.5)
    assert prop.log().count('stale state') == 1


def thrust_on(bus, s):
    """Publishes the state s; the THRUST computed on it."""
    n = bus.count('THRUST')
    bus.publish('STATE', s)
    return bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)[1]


@pytest.mark.parametrize('flag', ['position_valid', 'heading_valid', 'depth_valid'])
def test_state_not_known_zeroes_at_once(prop, bus, flag):
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    assert not zero(thrust_on(bus, state()))
    # A fresh state that does not know where the vehicle is: zero on that very state.
    s = state()
    setattr(s, flag, False)
    m = thrust_on(bus, s)
    assert zero(m) and 'not known' in m.reason
    # A valid one again: following the request.
    m = thrust_on(bus, state())
    assert not zero(m) and m.reason == ''


@pytest.mark.parametrize('field', ['depth', 'heading', 'position'])
def test_state_with_not_a_number_zeroes_at_once(prop, bus, field):
    """Found by fuzz_lcm_handlers: valid flags over a NaN must not reach the control law."""
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    s = state()
    setattr(s, field, [0.0, float('nan'), -1.0] if field == 'position' else float('nan'))
    m = thrust_on(bus, s)
    assert zero(m) and 'not a number' in m.reason
    assert all(math.isfinite(v) for v in m.voltage)


def test_state_from_the_future_still_goes_stale(prop, bus):
    """A state stamped an hour ahead (a bad clock, a bad message) does not stay fresh:
    the age is also counted from when it came."""
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    s = state()
    s.utime += 3600 * 10**6
    sent = now_us()  # before it can have been received
    bus.publish('STATE', s)
    got = bus.wait('THRUST', lambda m: m.reason.startswith('stale state'), timeout=3)
    assert got is not None, prop.log()
    t, m = got
    assert zero(m)
    assert 0.5 <= (m.utime - sent) / 1e6 <= 0.75


def test_source_stopping_zeroes_at_once(prop, bus):
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    feed_states(bus, 0.3)
    stopping = heartbeat(st=heartbeat_t.STATE_STOPPING)
    bus.publish('HEARTBEAT', stopping)
    t0 = time.monotonic()
    # States keep coming: the answer to the next one is zero.
    end = t0 + 2
    got = None
    while time.monotonic() < end and got is None:
        bus.publish('STATE', state())
        time.sleep(0.02)
        got = bus.wait('THRUST', lambda m: 'has stopped' in m.reason, timeout=0)
    assert got is not None, prop.log()
    waited = (got[1].utime - stopping.utime) / 1e6
    print('source stopping: thrusters zero %.3f s after its last heartbeat' % waited)
    assert zero(got[1]) and waited <= 0.25


def test_source_heartbeat_lost(prop, bus):
    last_hb = heartbeat()
    bus.publish('HEARTBEAT', last_hb)
    t_hb = time.monotonic()
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    end = t_hb + 3
    got = None
    while time.monotonic() < end and got is None:
        bus.publish('STATE', state())
        time.sleep(0.02)
        got = bus.wait('THRUST', lambda m: 'heartbeat' in m.reason and 'lost' in m.reason, timeout=0)
    assert got is not None, prop.log()
    # Message time: the THRUST's utime against the last heartbeat's (made before it was sent).
    waited = (got[1].utime - last_hb.utime) / 1e6
    print('source silent: thrusters zero %.3f s after its last heartbeat (timeout 1.5 s)' % waited)
    assert zero(got[1])
    assert 1.5 <= waited <= 1.5 + 0.25
    # A heartbeat again: following again.
    bus.publish('HEARTBEAT', heartbeat())
    time.sleep(0.05)
    n = bus.count('THRUST')
    s = state()
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    assert m.reason == '' and not zero(m)


def test_max_depth_surfaces(prop, bus):
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -4.5], 0.0))
    n = bus.count('THRUST')
    s = state(z=-4.2)
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    assert m.mode == waypoint_t.MODE_SURFACE and 'max_depth' in m.reason
    assert m.force[2] > 0 and m.wrench[2] > 0  # the vertical thruster pushes up
    assert abs(m.force[0]) < 1e-9 and abs(m.force[1]) < 1e-9  # nothing forward
    # Back above max_depth the latch holds until a new request comes.
    n = bus.count('THRUST')
    s = state(z=-3.0)
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    assert m.mode == waypoint_t.MODE_SURFACE
    bus.publish('WAYPOINT', waypoint([5, 0, -3], 0.0, seq=2))
    time.sleep(0.05)
    n = bus.count('THRUST')
    s = state(z=-3.0)
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    assert m.mode == waypoint_t.MODE_WAYPOINT and m.reason == ''


def test_stops_with_zero_thrust(prop, bus):
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
    feed_states(bus, 0.2)
    assert prop.stop() == 0
    time.sleep(0.1)
    last = bus.all('THRUST')[-1]
    assert zero(last) and last.reason == 'propulsion stopped'


def test_geometry_that_cannot_heave_is_refused(bin_path, run_dir, proc_env, lcm_url):
    p = Propulsion(bin_path, run_dir, proc_env, lcm_url,
                   extra='thruster_directions = {[1, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0]};')
    assert p.proc.wait(5) == 78
    assert 'cannot produce heave' in p.log()


def test_garbage_messages_do_not_crash(prop, bus):
    bus.lc.publish('STATE', b'\x00\x01garbage')
    bus.lc.publish('WAYPOINT', b'')
    w = waypoint([float('nan'), float('inf'), -1], float('nan'), mode=9)
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', w)
    n = bus.count('THRUST')
    s = state()
    s.heading = float('nan')
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    assert all(math.isfinite(v) and -5 <= v <= 5 for v in m.voltage)
    assert prop.proc.poll() is None


def test_sagging_supply_lowers_thrust_limits(prop, bus):
    from auv import dac_in_t
    bus.publish('HEARTBEAT', heartbeat())
    bus.publish('WAYPOINT', waypoint([20, 0, -1], 0.0))
    n = bus.count('THRUST')
    s = state()
    bus.publish('STATE', s)
    _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
    full = max(m.force)
    limit = 10 * 4.4482216152605
    assert m.scale == 1 and 0.5 * limit < full < limit  # within reach at the nominal supply
    # The bus sags to half its nominal 16 V: a quarter of the thrust per volt.
    d = dac_in_t()
    d.utime = now_us()
    d.n = 0
    d.volts = []
    d.supply_voltage = 8.0
    d.connected = True
    end = time.monotonic() + 3
    while time.monotonic() < end:
        bus.publish('DAC_IN', d)
        bus.publish('HEARTBEAT', heartbeat())
        n = bus.count('THRUST')
        s = state()
        bus.publish('STATE', s)
        _, m = bus.wait('THRUST', lambda m: m.state_utime == s.utime, start=n)
        if max(m.force) < full * 0.5:
            break
        time.sleep(0.1)
    assert abs(max(m.force) - 0.25 * limit) < 1e-6 and m.scale < 1
    # The voltage for that quarter thrust is the bench's for the full thrust.
    c = (0, 0.16966, -0.001414, -6.6346e-06)
    assert abs(max(m.voltage) - sum(c[k] * limit ** k for k in range(4))) < 1e-9
    end = time.monotonic() + 2
    while 'supply 8.00 V' not in prop.log() and time.monotonic() < end:
        time.sleep(0.02)
    assert 'supply 8.00 V against 16.00 V nominal: thrust limits at 25%' in prop.log()


def arming(st, reason='test'):
    from auv import arming_t
    a = arming_t()
    a.utime = a.since = now_us()
    a.state = st
    a.reason = reason
    a.battery_voltage = 16.0
    return a


def test_with_arming_required_nothing_drives_unless_running(bin_path, run_dir, proc_env, lcm_url, bus):
    """devices.arming on: no ARMING heard is zero thrust, running follows, a stale ARMING is
    zero again, aborted surfaces whatever the request (docs/running.md, "Arming")."""
    from auv import arming_t
    p = Propulsion(bin_path, run_dir, proc_env, lcm_url, extra='arming_timeout = 0.5;\n}\ndevices {\narming = "on";')
    try:
        assert bus.wait('THRUST', timeout=5) is not None, p.log()
        bus.publish('HEARTBEAT', heartbeat())
        bus.publish('WAYPOINT', waypoint([5, 0, -1], 0.0))
        time.sleep(0.1)
        m = thrust_on(bus, state())
        assert zero(m) and 'arming' in m.reason, m.reason
        # Armed but not running (the countdown): still zero.
        bus.publish('ARMING', arming(arming_t.COUNTDOWN))
        time.sleep(0.05)
        m = thrust_on(bus, state())
        assert zero(m) and m.reason == 'arming state countdown: not running', m.reason
        running = arming(arming_t.RUNNING)
        bus.publish('ARMING', running)
        time.sleep(0.05)
        m = thrust_on(bus, state())
        assert not zero(m) and m.force[0] > 1, m.reason
        # ARMING stops: zero once the last is older than arming_timeout (message time).
        last = running.utime
        got = bus.wait('THRUST', lambda m: m.reason.startswith('no arming state for'), timeout=3)
        assert got is not None, p.log()
        assert zero(got[1]) and 0.5 <= (got[1].utime - last) / 1e6 <= 0.75
        # Aborted: the vehicle surfaces although the request is a waypoint ahead at 1 m.
        bus.publish('ARMING', arming(arming_t.ABORTED, 'leak: surfacing'))
        time.sleep(0.05)
        m = thrust_on(bus, state())
        assert m.mode == waypoint_t.MODE_SURFACE and m.reason == 'aborted: surfacing', (m.mode, m.reason)
        bus.publish('ARMING', arming(arming_t.KILLED))
        time.sleep(0.05)
        assert zero(thrust_on(bus, state()))
    finally:
        p.stop()
