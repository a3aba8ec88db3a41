"""The demo mission's ways out of a hard pool's traps (docs/behaviors.md, "The demo mission in
a hard pool"): DropOnBin goes back to where it saw a bin that left the view, and only halfway
toward one placed from the image's edge (fed frames, judged on the mission clock); SearchBins
retries wider when it found nothing, and HomeOnPinger outvotes reflected pings (the demo on the
simulator, judged on the simulator's truth and the mission's time)."""
import re
import time

import lcm

import auv
import auvtools
from test_behavior import Listener, run_behavior
from test_sim_hard import run_demo

DROP_MISSION = 'main() { queueBehavior(new DropOnBin(40)); }\n'


def frame(seq, detections):
    f = auv.frame_event_t()
    f.utime = int(time.time() * 1e6)
    f.camera, f.sequence, f.width, f.height, f.channels, f.encoding = 'down', seq, 640, 480, 3, 'jpeg'
    f.data = b'\xff\xd8\xff\xd9'
    f.size = len(f.data)
    f.detections = []
    for centre, world in detections:
        d = auv.detection_t()
        d.kind, d.center_px, d.score, d.has_position = 'bin', list(centre), 0.9, True
        d.corners_px = [[0, 0]] * 4
        d.position_vehicle, d.position_world, d.size_px = [0, 0, -3], list(world), [100, 60]
        f.detections.append(d)
    f.n_detections = len(f.detections)
    f.vision_ms = 1.0
    return f


def test_drop_on_bin_goes_back_to_where_it_saw_a_bin_that_left_the_view(bin_path, proc_env, lcm_url, tmp_path):
    lis = Listener(lcm_url, ['WAYPOINT', 'BEHAVIOR_EVENT', 'CAMERA_CMD'])
    lc = lcm.LCM(auvtools.frames_url(lcm_url))  # the frames travel on their own group

    def feed(p):
        # The vehicle stays at the origin (no state): a bin seen in the middle of the image at
        # [1, 0]; then none (it left the view) until the behavior has looked over its estimate
        # and from where it saw it; then one at the image's right edge placed at [2, 0].
        seq, phase, start = 0, 'centred', time.time()
        while p.poll() is None and time.time() < start + 15:
            time.sleep(0.05)
            if not lis.got['CAMERA_CMD']:
                continue
            if phase == 'centred' and time.time() > start + 1.5:
                phase = 'gone'
            if phase == 'gone' and sum(e.kind == 'print' for e in lis.got['BEHAVIOR_EVENT']) >= 2:
                phase, edge_from = 'edge', time.time()
            if phase == 'edge' and time.time() > edge_from + 1:
                phase = 'quiet'
            dets = {'centred': [((320, 240), (1, 0, -4.58))], 'edge': [((625, 240), (2, 0, -4.58))]}.get(phase, [])
            lc.publish('FRAME_DOWN', frame(seq, dets).encode())
            seq += 1

    code, out, err = run_behavior(bin_path, proc_env, DROP_MISSION, tmp_path, during=feed, timeout=40)
    lis.stop()
    assert code == 0, err
    wps = [w for w in lis.got['WAYPOINT'] if w.mode == auv.waypoint_t.MODE_WAYPOINT]
    toward = [w for w in wps if abs(w.position[0] - 1) < 1e-9 and abs(w.position[1]) < 1e-9]
    assert toward, [tuple(w.position) for w in wps]
    prints = [e for e in lis.got['BEHAVIOR_EVENT'] if e.kind == 'print']
    assert len(prints) >= 2, prints
    assert prints[0].text == 'bin out of view: to [1.00, 0.00], its last estimate', prints
    assert prints[1].text == 'bin out of view: to [0.00, 0.00], where it was seen from', prints
    # Three seconds of mission time without a bin (the last frame with one moved the waypoint),
    # then three more.
    last_seen = max(w.utime for w in toward if w.utime < prints[0].utime)
    assert 3.0 <= (prints[0].utime - last_seen) / 1e6 < 3.6
    assert 3.0 <= (prints[1].utime - prints[0].utime) / 1e6 < 3.6
    back = [w for w in wps if w.utime >= prints[1].utime and abs(w.position[0]) < 1e-9 and abs(w.position[1]) < 1e-9]
    assert back
    # From the image's edge, only halfway toward the estimate: [1, 0], never [2, 0]; and not
    # counted as centred (no drop, the behavior times out).
    # (until the next re-centring, which goes over that estimate)
    until = prints[2].utime if len(prints) > 2 else float('inf')
    after = [tuple(w.position[:2]) for w in wps if back[0].utime < w.utime < until]
    assert (1.0, 0.0) in after and all(abs(x - 2) > 1e-6 for x, _ in after), after
    leave = [e for e in lis.got['BEHAVIOR_EVENT'] if e.kind == 'leave']
    assert leave and leave[0].text == 'timed out: no bin centred'


def behaviors_of(out):
    return dict(re.findall(r'^  (\S+)\s{2,}(.*)$', out, re.M))


def scores(out):
    marker = re.search(r'marker 1 landed at \[[-\d.]+, [-\d.]+\]: ([\d.]+) m from the nearest bin centre', out)
    pinger = re.search(r'score\s+([\d.]+) m from the pinger', out)
    return float(marker.group(1)) if marker else None, float(pinger.group(1)) if pinger else None


def test_a_search_that_finds_nothing_is_retried_wider(tmp_path, lcm_url):
    """A bin at y -4.3, out of the first lawnmower's view (its legs turn at y -0.5, the camera
    seeing about 2.8 m to either side from 1 m deep, the whole bin about 2.3 m), inside the
    wider ones' (their legs turn at y -1.25 and -2)."""
    p = run_demo(tmp_path, lcm_url, 'sim.conf', 'pool.bins={[5, -4.3, 0]}')
    out = p.stdout
    assert p.returncode == 0, out + p.stderr
    b = behaviors_of(out)
    assert b['SearchBins'].startswith('bin seen at'), out
    events = (tmp_path / 'hard' / 'behavior.log').read_text()
    retries = re.findall(r'print: nothing seen: search (\d), wider', events)
    assert retries and retries[0] == '2', events
    marker, pinger = scores(out)
    assert marker is not None and marker < 0.3 and pinger < 1.5, out


def test_homing_outvotes_reflected_pings(tmp_path, lcm_url):
    """Two pings in five by a reflection (the surface's or a wall's): the vehicle still ends
    over the pinger, within HomeOnPinger's 240 s of mission time, and says what it rejected."""
    p = run_demo(tmp_path, lcm_url, 'sim.conf', 'sim.acoustics_multipath=0.4')
    out = p.stdout
    assert p.returncode == 0, out + p.stderr
    m = re.match(r'above the pinger after (\d+) pings \((\d+) rejected\)', behaviors_of(out)['HomeOnPinger'])
    assert m and int(m.group(2)) >= 2, out
    _, pinger = scores(out)
    assert pinger is not None and pinger < 1.5, out


def test_drop_on_bin_keeps_to_one_bin_of_two_in_view(bin_path, proc_env, lcm_url, tmp_path):
    """Two bins in the middle of the view, their scores taking turns: the vehicle keeps
    heading for the first it chose, not for whichever scores higher in each frame."""
    lis = Listener(lcm_url, ['WAYPOINT', 'CAMERA_CMD'])
    lc = lcm.LCM(auvtools.frames_url(lcm_url))  # the frames travel on their own group

    def feed(p):
        seq, start = 0, time.time()
        while p.poll() is None and time.time() < start + 3:
            time.sleep(0.05)
            if not lis.got['CAMERA_CMD']:
                continue
            f = frame(seq, [((300, 230), (1, 0, -4.58)), ((340, 250), (1, 1.5, -4.58))])
            f.detections[seq % 2].score = 0.95  # each frame the other scores higher
            lc.publish('FRAME_DOWN', f.encode())
            seq += 1

    code, out, err = run_behavior(bin_path, proc_env, 'main() { queueBehavior(new DropOnBin(15)); }\n', tmp_path,
                                  during=feed, timeout=40)
    lis.stop()
    assert code == 0, err
    targets = {tuple(w.position[:2]) for w in lis.got['WAYPOINT'] if w.mode == auv.waypoint_t.MODE_WAYPOINT}
    assert len(targets) == 1 and targets <= {(1.0, 0.0), (1.0, 1.5)}, targets
