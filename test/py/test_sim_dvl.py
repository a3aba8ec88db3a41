"""The simulator's DVL: PD0 on a pseudo-terminal, read by a decoder written here
(from Teledyne RDI's layout, not the project's lib/pd0) and by the project's
own auv-dvl --dump, and checked against SIM_TRUTH and the documented mounting
geometry (docs/simulator.md, "DVL")."""
import calendar
import json
import math
import os
import struct
import subprocess

import pytest

from sensorkit import pd0_ensembles
from simrun import Sim, Truth, open_raw, read_for, run_on_sim_devices


def decode_pd0(data):
    """The ensembles in a byte stream (sensorkit.pd0_ensembles), each decoded into the fields
    the tests check."""
    out = []
    for ens in pd0_ensembles(data):
        e = {'n_types': ens[5]}
        offsets = struct.unpack_from('<%dH' % e['n_types'], ens, 6)
        for off in offsets:
            b = ens[off:len(ens) - 2]
            kind = struct.unpack_from('<H', b)[0]
            if kind == 0x0000:
                e['beams'] = b[8]
                e['up'] = bool(b[4] & 0x80)
                e['beam_angle'] = {0: 15, 1: 20, 2: 30}.get(b[5] & 3)
                e['coord'] = ('beam', 'instrument', 'ship', 'earth')[(b[25] >> 3) & 3]
            elif kind == 0x0080:
                e['number'] = struct.unpack_from('<H', b, 2)[0] | (b[11] << 16)
                e['heading'] = struct.unpack_from('<H', b, 18)[0] / 100.0
                e['pitch'], e['roll'] = (v / 100.0 for v in struct.unpack_from('<hh', b, 20))
                century, year, month, day, hour, minute, sec, hund = b[57:65]
                e['utime'] = (calendar.timegm((century * 100 + year, month, day, hour, minute, sec)) * 1000000
                              + hund * 10000)
            elif kind == 0x0600:
                vel = struct.unpack_from('<4h', b, 24)
                e['bt_velocity'] = [None if v == -32768 else v / 1000.0 for v in vel]
                lsb = struct.unpack_from('<4H', b, 16)
                e['bt_range'] = [(lsb[k] | (b[77 + k] << 16)) / 100.0 for k in range(4)]
        out.append(e)
    return out


MOUNT = ['dvl.zero_heading=-3*PI/4', 'dvl.angle_to_forward=3*PI/4', 'dvl.offset_from_center=[0,0.25,0]']
MOVING = ['sim.start_position=[2,1,-2]', 'sim.start_heading=0.6', 'sim.start_velocity=[0.4,-0.15,0]',
          'sim.start_yaw_rate=0.3', 'sim.dvl_dropout=0', 'sim.dvl_beam_dropout=0']


def ping_and_read(sim, seconds):
    """Starts the simulated DVL pinging (CS, as auv-dvl does) on its line opened raw: what
    it sends within seconds."""
    fd = open_raw(sim.devices['dvl.device'])
    try:
        os.write(fd, b'CS\r')
        return read_for(fd, seconds)
    finally:
        os.close(fd)


def point_velocity(t, lever):
    """World velocity of a point fixed to the vehicle (truth velocity plus omega x r)."""
    c, s = math.cos(t.heading), math.sin(t.heading)
    rx, ry = c * lever[0] - s * lever[1], s * lever[0] + c * lever[1]
    return (t.velocity[0] - t.angular_velocity * ry, t.velocity[1] + t.angular_velocity * rx, t.velocity[2])


@pytest.fixture(params=['instrument'])
def moving_sim(request, bin_path, run_dir, proc_env, lcm_url):
    sets = MOUNT + MOVING + ['sim.dvl_coord="%s"' % request.param]
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets) as sim:
        truth = Truth(lcm_url)
        yield sim, truth, request.param
        truth.close()


def test_dvl_is_silent_until_cs_then_streams_at_8_hz(moving_sim):
    sim, truth, coord = moving_sim
    fd = open_raw(sim.devices['dvl.device'])
    try:
        assert read_for(fd, 0.8) == b'', 'the DVL must not send before the start-pinging command'
        os.write(fd, b'CS\r\n')
        data = read_for(fd, 2.0)
    finally:
        os.close(fd)
    ens = decode_pd0(data)
    assert 12 <= len(ens) <= 20, '%d ensembles in 2 s' % len(ens)
    numbers = [e['number'] for e in ens]
    assert numbers == list(range(numbers[0], numbers[0] + len(numbers)))
    for e in ens:
        assert e['beams'] == 4 and e['coord'] == coord and not e['up'] and e['beam_angle'] == 20


@pytest.mark.parametrize('moving_sim', ['instrument', 'ship', 'earth'], indirect=True)
def test_dvl_velocity_heading_and_range_follow_the_truth_through_the_mounting(moving_sim):
    sim, truth, coord = moving_sim
    zero_heading, angle_to_forward, lever = -3 * math.pi / 4, 3 * math.pi / 4, (0, 0.25, 0)
    data = ping_and_read(sim, 1.5)
    ens = decode_pd0(data)
    assert len(ens) >= 8
    checked = 0
    for e in ens:
        t = truth.nearest(e['utime'])
        assert t is not None and abs(t.utime - e['utime']) < 20000
        # The instrument's forward (Y) axis points angle_to_forward from the vehicle's forward;
        # BT velocity is the bottom relative to the instrument: X starboard, Y forward, Z up
        # (instrument and ship alike with no heading alignment or tilt); in earth coordinates
        # east, north, up, with north at the world angle zero_heading.
        yaw = t.heading + angle_to_forward
        assert e['coord'] == coord
        fwd = zero_heading if coord == 'earth' else yaw
        x, y, z = e['bt_velocity'][:3]
        bottom = (y * math.cos(fwd) + x * math.sin(fwd), y * math.sin(fwd) - x * math.cos(fwd), z)
        v = point_velocity(t, lever)
        for k in range(3):
            assert -bottom[k] == pytest.approx(v[k], abs=0.02), (k, e, t.velocity)
        # Compass: the instrument's forward, clockwise from north; north at the world angle zero_heading.
        want = math.degrees(zero_heading - yaw) % 360
        diff = (e['heading'] - want + 180) % 360 - 180
        assert abs(diff) < 1.0, (e['heading'], want)
        altitude = t.position[2] + 4.58
        for r in e['bt_range']:
            assert r == pytest.approx(altitude, abs=0.06)
        checked += 1
    assert checked >= 8
    # The vehicle really turned and moved during the capture: the test saw more than one pose.
    assert abs(truth.all()[-1].heading - truth.all()[0].heading) > 0.1


def test_project_decoder_reads_the_simulated_stream(moving_sim, bin_path, tmp_path):
    sim, truth, coord = moving_sim
    data = ping_and_read(sim, 1.5)
    raw = tmp_path / 'sim.pd0'
    raw.write_bytes(data)
    mine = decode_pd0(data)
    res = subprocess.run([bin_path('dvl'), '--dump', str(raw)], capture_output=True, text=True, timeout=20)
    assert res.returncode == 0, res.stderr
    theirs = [json.loads(line) for line in res.stdout.splitlines() if line.strip()]
    assert len(theirs) == len(mine) >= 8
    for a, b in zip(mine, theirs):
        assert b['ensemble'] == a['number']
        assert b['coord'] == a['coord']
        assert b['heading_deg'] == pytest.approx(a['heading'], abs=0.011)
        assert b['bt_velocity_mps'] == pytest.approx(a['bt_velocity'], abs=0.0011)
        assert b['bt_range_m'] == pytest.approx(a['bt_range'], abs=0.011)


def test_dvl_drops_out_as_configured(bin_path, run_dir, proc_env):
    with Sim(bin_path('sim'), run_dir, proc_env, warp=10,
             sets=['sim.dvl_dropout=0.3', 'sim.dvl_beam_dropout=0.3', 'sim.start_position=[0,0,-1]']) as sim:
        data = ping_and_read(sim, 2.0)
    ens = decode_pd0(data)
    assert len(ens) > 100
    lost = sum(1 for e in ens if e['bt_velocity'][0] is None)
    three_beam = sum(1 for e in ens if e['bt_velocity'][0] is not None and e['bt_velocity'][3] is None)
    # 30 % each, with binomial spread over more than 100 ensembles
    assert 0.15 * len(ens) < lost < 0.45 * len(ens)
    assert 0.1 * len(ens) < three_beam < 0.4 * len(ens)
    for e in ens:
        if e['bt_velocity'][0] is None:
            assert e['bt_range'] == [0, 0, 0, 0]


@pytest.mark.parametrize('coord', ['instrument', 'ship', 'earth'])
def test_the_dvl_process_recovers_heading_and_velocity_in_every_frame(coord, bin_path, run_dir, proc_env, lcm_url):
    """auv-dvl on the simulator's line, with the mounting of config/sim.conf: its STATE
    heading and world velocity are the truth's."""
    from auv import vehicle_state_t
    sets = MOVING[:4] + ['sim.dvl_coord="%s"' % coord, 'sim.dvl_dropout=0']
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets):
        truth = Truth(lcm_url)
        states = run_on_sim_devices(bin_path, 'dvl', run_dir, proc_env, lcm_url, 'STATE', vehicle_state_t, 3)
        truth_msgs = truth.all()
        truth.close()
    good = [s for s in states if s.velocity_valid and s.heading_valid]
    assert len(good) >= 12, (len(states), (run_dir / 'dvl.out').read_text())
    for s in good[4:]:  # after the yaw-rate filter has settled
        t = min(truth_msgs, key=lambda m: abs(m.utime - s.dvl_utime))
        dh = (s.heading - t.heading + math.pi) % (2 * math.pi) - math.pi
        assert abs(dh) < math.radians(1.5), (s.heading, t.heading)
        assert s.velocity[0] == pytest.approx(t.velocity[0], abs=0.03)
        assert s.velocity[1] == pytest.approx(t.velocity[1], abs=0.03)


# A bin under the forward beam: the vehicle 1 m deep at heading 0 with the DVL at its centre,
# aligned with it, so beam 3 (forward) meets the floor 3.58 tan(20 deg) = 1.30 m ahead, on the
# bin's dark interior (0.75 m by 0.45 m inside the border).
OVER_A_BIN = ['dvl.angle_to_forward=0', 'dvl.offset_from_center=[0,0,0]', 'sim.start_position=[2,1,-1]',
              'pool.bins={[3.3, 1, 0]}', 'sim.dvl_dropout=0', 'sim.dvl_beam_dropout=0']


def dvl_capture(bin_path, run_dir, proc_env, sets, seconds, warp=None):
    with Sim(bin_path('sim'), run_dir, proc_env, sets=sets, warp=warp) as sim:
        data = ping_and_read(sim, seconds)
    return decode_pd0(data)


def test_a_beam_over_a_bins_dark_interior_loses_its_return(bin_path, run_dir, proc_env):
    ens = dvl_capture(bin_path, run_dir, proc_env, OVER_A_BIN + ['sim.dvl_weak_beam_loss=1'], 1.5)
    assert len(ens) >= 8
    for e in ens:
        # Beam 3 has no range; the other three still give a solution, without error velocity.
        assert e['bt_range'][2] == 0 and all(r > 3 for i, r in enumerate(e['bt_range']) if i != 2), e
        assert e['bt_velocity'][0] is not None and e['bt_velocity'][3] is None, e
    # Away from the bin, the same beam is heard.
    clear = dvl_capture(bin_path, run_dir, proc_env, OVER_A_BIN + ['sim.dvl_weak_beam_loss=1', 'pool.bins={}'], 1.0)
    assert clear and all(all(r > 3 for r in e['bt_range']) and e['bt_velocity'][3] is not None for e in clear)


def test_a_beam_over_a_bin_gives_outliers(bin_path, run_dir, proc_env):
    ens = dvl_capture(bin_path, run_dir, proc_env, OVER_A_BIN + ['sim.dvl_weak_beam_outlier=1'], 1.5)
    assert len(ens) >= 8
    for e in ens:
        starboard, forward, _, error = e['bt_velocity']
        # The vehicle barely moves: the solution is off by 0.1 to 0.5 m/s along the forward
        # beam, and the beams disagree (the error velocity).
        assert 0.09 < abs(forward) < 0.52 and abs(starboard) < 0.03, e
        assert abs(error) > 0.04, e


def test_steep_pitch_or_roll_loses_the_beam_tilted_away(bin_path, run_dir, proc_env):
    sets = OVER_A_BIN + ['pool.bins={}', 'sim.hull_sway=8', 'sim.hull_sway_tau=1', 'sim.dvl_tilt_limit=6',
                         'sim.dvl_weak_beam_loss=1']
    ens = dvl_capture(bin_path, run_dir, proc_env, sets, 2.0, warp=10)
    assert len(ens) > 100
    # Which beam a tilt takes further from the vertical: bow up the forward one (3), bow down
    # the aft (4), starboard down the port one (2), starboard up the starboard one (1).
    seen = {'level': 0, 'one lost': 0, 'no lock': 0}
    for e in ens:
        p, r = e['pitch'], e['roll']
        if max(abs(p), abs(r)) < 5.5:
            assert all(x > 3 for x in e['bt_range']), e
            seen['level'] += 1
            continue
        if min(abs(p), abs(r)) < 5.5 and max(abs(p), abs(r)) > 6.5:
            beam = (2 if p > 0 else 3) if abs(p) > 6.5 else (1 if r > 0 else 0)
            assert e['bt_range'][beam] == 0 and e['bt_velocity'][3] is None, e
            assert all(x > 3 for i, x in enumerate(e['bt_range']) if i != beam), e
            seen['one lost'] += 1
        elif min(abs(p), abs(r)) > 6.5:
            assert e['bt_range'] == [0, 0, 0, 0] and e['bt_velocity'][0] is None, e  # two beams: no lock
            seen['no lock'] += 1
    assert all(seen.values()), seen
