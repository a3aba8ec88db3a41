"""The behavior process: events to the active behavior, the queue, errors and limits,
compiled behaviors, frames and saveImage, and replay of a recorded run."""
import json
import os
import subprocess
import sys
import threading
import time

import lcm
import pytest

import auvtools

import auv

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

MISSION = r'''
behavior Counter {
  real n = 0;
  method onEnter(robot, t) { print("enter at ", t, "\n"); setWaypoint([1, 2, -1], PI / 2); }
  method onThink(robot, t) { n += 1; if (n >= 3) leave(); }
  method onLeave(robot, t) { print("left after ", n, " thinks\n"); }
  method toString() { return "Counter"; }
}
behavior Spinner {
  method onThink(robot, t) { while (1) { } }
  method toString() { return "Spinner"; }
}
behavior Hoarder {
  list l;
  method onThink(robot, t) { while (1) { l.add("a string that takes some room " + t); } }
  method toString() { return "Hoarder"; }
}
behavior Broken {
  method onEnter(robot, t) { print("depth ", robot.depth, "\n"); }
  method onThink(robot, t) { x = robot.nosuch; }
  method toString() { return "Broken"; }
}
main() {
  queueBehavior(new Counter());
  queueBehavior(new Spinner());
  queueBehavior(new Hoarder());
  queueBehavior(new Broken());
  queueBehavior(new HoldDepth(1.0, 0.3));
}
'''


class Listener:
    """Collects what the behavior publishes, in a thread."""

    def __init__(self, url, channels):
        self.lc = lcm.LCM(url)
        self.got = {c: [] for c in channels}
        types = {'BEHAVIOR_EVENT': auv.behavior_event_t, 'WAYPOINT': auv.waypoint_t, 'CAMERA_CMD': auv.camera_cmd_t,
                 'DROPPER': auv.dropper_t, 'TICK': auv.tick_t}
        for c in channels:
            self.lc.subscribe(c, lambda ch, data, t=types[c]: self.got[ch].append(t.decode(data)))
        self.running = True
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def loop(self):
        while self.running:
            self.lc.handle_timeout(50)

    def stop(self):
        self.running = False
        self.thread.join()


def run_behavior(bin_path, proc_env, mission, tmp_path, extra=(), warp='5', timeout=30, during=None):
    path = tmp_path / 'mission.auv'
    path.write_text(mission)
    env = dict(proc_env, AUV_WARP=warp)
    p = subprocess.Popen([bin_path('behavior'), '--mission', str(path)] + list(extra), env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if during:
        during(p)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def test_behaviors_run_in_order_and_errors_end_only_the_behavior(bin_path, proc_env, lcm_url, tmp_path, run_dir):
    lis = Listener(lcm_url, ['BEHAVIOR_EVENT', 'WAYPOINT'])
    time.sleep(0.2)
    code, out, err = run_behavior(bin_path, proc_env, MISSION, tmp_path,
                                  ['--budget', '2000000', '--set', 'behavior.memory_mb=4'])
    time.sleep(0.3)
    lis.stop()
    assert code == 0, err
    ev = [(e.kind, e.behavior, e.text) for e in lis.got['BEHAVIOR_EVENT'] if e.kind in ('enter', 'leave', 'mission_end')]
    names = [(k, b) for k, b, _ in ev]
    assert names == [('enter', 'Counter'), ('leave', 'Counter'), ('enter', 'Spinner'), ('leave', 'Spinner'),
                     ('enter', 'Hoarder'), ('leave', 'Hoarder'), ('enter', 'Broken'), ('leave', 'Broken'),
                     ('enter', 'HoldDepth[1,0.3]'), ('leave', 'HoldDepth[1,0.3]'), ('mission_end', '')]
    reasons = {b: t for k, b, t in ev if k == 'leave'}
    assert reasons['Counter'] == 'done'
    assert 'instruction budget exceeded' in reasons['Spinner'] and 'mission.auv:10' in reasons['Spinner']
    assert 'memory' in reasons['Hoarder']
    assert "no member 'nosuch'" in reasons['Broken'] and 'mission.auv:20' in reasons['Broken']
    assert 'enter at 0\n' in out and 'left after 3 thinks\n' in out
    # Errors carry the stack and go to the shared error log.
    errors = (run_dir / 'errors.log').read_text()
    assert 'at Spinner.onThink (' in errors and 'at Broken.onThink (' in errors
    wp = lis.got['WAYPOINT']
    assert wp[0].mode == auv.waypoint_t.MODE_WAYPOINT and list(wp[0].position) == [1, 2, -1]
    assert abs(wp[0].heading - 1.5707963267948966) < 1e-12
    assert any(w.mode == auv.waypoint_t.MODE_HOLD and w.depth == 1.0 for w in wp)
    assert wp[-1].mode == auv.waypoint_t.MODE_IDLE  # the mission's end leaves the thrusters at zero
    # The state log has a line a pass, the event log the decisions. The passes the mission
    # must have made: Counter's three thinks, one each for the three that fail on their first
    # think, and at least one of HoldDepth's (more when the machine keeps the timer's pace).
    assert len((run_dir / 'state.log').read_text().splitlines()) >= 3 + 3 + 1
    assert 'leave Counter: done' in (run_dir / 'events.log').read_text()


def test_a_mission_that_does_not_compile_is_refused_with_every_error(bin_path, proc_env, tmp_path):
    code, out, err = run_behavior(bin_path, proc_env, 'main() { x = ; y = tragetPosition; }\n', tmp_path)
    assert code == 65
    assert 'mission.auv:1:' in err and 'error:' in err


def test_mission_time_limit_ends_the_mission(bin_path, proc_env, tmp_path, lcm_url):
    lis = Listener(lcm_url, ['BEHAVIOR_EVENT'])
    time.sleep(0.2)
    code, out, err = run_behavior(bin_path, proc_env, '''
behavior Forever { method toString() { return "Forever"; } }
main() { missionTimeLimit(0.5); queueBehavior(new Forever()); queueBehavior(new Forever()); }
''', tmp_path, warp='10')
    time.sleep(0.2)
    lis.stop()
    assert code == 124, err
    end = [e for e in lis.got['BEHAVIOR_EVENT'] if e.kind == 'mission_end']
    assert end and end[0].status == 124 and 'time limit' in end[0].text
    leaves = [e for e in lis.got['BEHAVIOR_EVENT'] if e.kind == 'leave']
    assert len(leaves) == 1 and 'time limit' in leaves[0].text


def test_a_tick_from_another_publisher_is_not_obeyed(bin_path, proc_env, tmp_path, lcm_url, run_dir):
    """Live, the mission runs on its own ticks: a TICK from elsewhere (here one from far in
    the future, which would have tripped the time limit) is ignored, reported once and
    counted in the heartbeat."""
    lc = lcm.LCM(lcm_url)
    beats = []
    lc.subscribe('HEARTBEAT', lambda ch, data: beats.append(auv.heartbeat_t.decode(data)))

    def inject(p):
        time.sleep(1.0)
        for i in range(5):
            t = auv.tick_t()
            t.utime = int(time.time() * 1e6) + 10**12
            t.sequence = 1000 + i
            t.state = auv.vehicle_state_t()
            t.n_inputs = 0
            lc.publish('TICK', t.encode())
            time.sleep(0.05)
        end = time.monotonic() + 3
        while time.monotonic() < end and not any(
                b.name == 'behavior' and dict(zip(b.counter_names, b.counters)).get('foreign_ticks', 0) >= 5
                for b in beats):
            lc.handle_timeout(100)

    code, out, err = run_behavior(bin_path, proc_env, '''
behavior Wait { method onThink(robot, t) { if (t > 3) leave(); } method toString() { return "Wait"; } }
main() { missionTimeLimit(100); queueBehavior(new Wait()); }
''', tmp_path, warp='2', during=inject)
    assert code == 0, err
    counts = [dict(zip(b.counter_names, b.counters)).get('foreign_ticks', 0) for b in beats if b.name == 'behavior']
    assert counts and max(counts) == 5
    errors = (run_dir / 'errors.log').read_text()
    assert errors.count('a tick this behavior did not publish') == 1
    assert 'time limit of' not in (run_dir / 'events.log').read_text()


SLOW_FRAMES_MISSION = r"""
behavior Slow {
  real frames = 0;
  real work = 0;
  method onEnter(robot, t) { startDownCamera(1); }
  method onFrame(robot, t, camera, image) {
    frames += 1;
    for (i = 0; i < 3000000; i += 1) { work += 0.5; }
  }
  method onThink(robot, t) { if (t > 5) leave(); }
  method toString() { return "Slow"; }
}
main() { queueBehavior(new Slow()); }
"""


def test_a_lagging_behavior_is_not_handed_a_backlog_of_frames(bin_path, proc_env, lcm_url, tmp_path, run_dir):
    """Frames come far faster than the behavior's onFrame can take them (50 a second,
    each handler three million rounds of a loop, tens of ms). liblcm keeps at most
    AUV_FRAMES_QUEUE_DEPTH (2; auv_proc_subscribe_frames, lib/proc) of them waiting while the handlers run,
    so once the behavior lags each tick names the few that waited, not a backlog: with
    liblcm's default of 30 every tick named about 30, the handlers took seconds a tick,
    the behavior's heartbeat lapsed and its memory grew by megabytes. Most frames are
    never handed to it at all (the frames' logger still records them)."""
    lis = Listener(lcm_url, ['TICK'])
    lc = lcm.LCM(auvtools.frames_url(lcm_url))
    payload = bytes(40000)  # a frame's size; the behavior reads no pixel of it here
    sent = []

    def feed(p):
        seq = 0
        while p.poll() is None and seq < 1000:
            f = auv.frame_event_t()
            f.utime = int(time.time() * 1e6)
            f.camera, f.sequence, f.width, f.height, f.channels, f.encoding = 'down', seq, 640, 480, 3, 'jpeg'
            f.size, f.data = len(payload), payload
            f.n_detections, f.detections = 0, []
            lc.publish('FRAME_DOWN', f.encode())
            sent.append(seq)
            seq += 1
            time.sleep(0.02)

    code, out, err = run_behavior(bin_path, proc_env, SLOW_FRAMES_MISSION, tmp_path, ['--budget', '100000000'],
                                  warp='1', during=feed)
    time.sleep(0.3)
    lis.stop()
    assert code == 0, err
    named = [sum(1 for c in t.input_channel[:t.n_inputs] if c == 'FRAME_DOWN') for t in lis.got['TICK']]
    assert len(sent) > 150 and sum(named) > 20  # frames flowed, and the behavior took some
    assert sum(named) < 0.8 * len(sent)  # it lagged: frames were dropped, never handed to it
    # The first ticks name what came before the behavior lagged. After them a tick names
    # what waited while the handlers ran (2) and what came in the tick's 100 ms after
    # them (about 5): never the 30 or more liblcm's default queue kept.
    with_frames = [i for i, n in enumerate(named) if n]
    lagging = named[with_frames[1] + 1:]
    assert len(lagging) > 10 and max(lagging) <= 16, named


FRAME_MISSION = r'''
behavior Looker {
  real frames = 0;
  method onEnter(robot, t) { startDownCamera(1); }
  method onFrame(robot, t, camera, image) {
    frames += 1;
    bins = findBins(image);
    print("frame ", camera, " ", image.width, "x", image.height, " bins ", bins.size(), "\n");
    if (bins.size() > 0) print("bin at ", bins[0].position, " score ", bins[0].score, "\n");
    print("saved ", saveImage(image, "down_" + frames + ".jpg"), "\n");
    print("refused ", saveImage(image, "../escape.jpg"), "\n");
    if (frames >= 2) leave();
  }
  method toString() { return "Looker"; }
}
main() { queueBehavior(new Looker()); }
'''


def test_frames_reach_the_behavior_that_started_the_camera(bin_path, proc_env, lcm_url, tmp_path, run_dir):
    lis = Listener(lcm_url, ['CAMERA_CMD'])
    lc = lcm.LCM(auvtools.frames_url(lcm_url))  # the cameras' events travel on the frames' group
    jpeg = b'\xff\xd8\xff\xe0' + bytes(range(256)) * 4 + b'\xff\xd9'

    def feed(p):
        deadline = time.time() + 10
        seq = 0
        while p.poll() is None and time.time() < deadline:
            time.sleep(0.05)
            if not lis.got['CAMERA_CMD']:
                continue
            f = auv.frame_event_t()
            f.utime = int(time.time() * 1e6)
            f.camera, f.sequence, f.width, f.height, f.channels, f.encoding = 'down', seq, 640, 480, 3, 'jpeg'
            f.size, f.data = len(jpeg), jpeg
            d = auv.detection_t()
            d.kind, d.center_px, d.score, d.has_position = 'bin', [320, 240], 0.9, True
            d.corners_px = [[0, 0]] * 4
            d.position_vehicle, d.position_world, d.size_px = [0, 0, -3], [2.5, 4, -4.58], [100, 60]
            f.n_detections, f.detections = 1, [d]
            f.vision_ms = 1.0
            lc.publish('FRAME_DOWN', f.encode())
            f2 = f  # a front frame: this behavior did not start that camera
            f2.camera = 'front'
            lc.publish('FRAME_FRONT', f2.encode())
            seq += 1

    # A link planted in the run directory does not lead saveImage out of it.
    (run_dir / 'down_2.jpg').symlink_to(tmp_path / 'outside.jpg')
    code, out, err = run_behavior(bin_path, proc_env, FRAME_MISSION, tmp_path, during=feed)
    lis.stop()
    assert code == 0, err
    assert out.count('frame down 640x480 bins 1\n') == 2
    assert 'frame front' not in out
    assert 'bin at [2.5, 4, -4.58] score 0.9\n' in out
    assert out.count('saved 1\n') == 1 and out.count('saved 0\n') == 1 and out.count('refused 0\n') == 2
    assert (run_dir / 'down_1.jpg').read_bytes() == jpeg
    assert not (run_dir.parent / 'escape.jpg').exists()
    assert not (tmp_path / 'outside.jpg').exists() and (run_dir / 'down_2.jpg').is_symlink()
    assert 'refused' in (run_dir / 'errors.log').read_text()
    cmds = [(c.camera, c.mode) for c in lis.got['CAMERA_CMD']]
    assert cmds[0] == ('down', auv.camera_cmd_t.MODE_COLOR) and ('down', auv.camera_cmd_t.MODE_OFF) in cmds


def test_replay_of_a_recorded_run_is_identical_twice(bin_path, proc_env, lcm_url, tmp_path, run_dir):
    log = run_dir / 'mission.lcmlog'
    logger = subprocess.Popen(['lcm-logger', '-q', '-f', '--lcm-url=' + lcm_url, str(log)])
    time.sleep(0.3)
    lc = lcm.LCM(lcm_url)

    def states(p):
        # The vehicle moves while the mission runs: the replay must see the same states.
        i = 0
        while p.poll() is None:
            s = auv.vehicle_state_t()
            s.utime = int(time.time() * 1e6)
            s.position = [0.01 * i, 0.0, -0.02 * i]
            s.depth = 0.02 * i
            s.heading = 0.001 * i
            s.position_valid = s.heading_valid = s.depth_valid = True
            lc.publish('STATE', s.encode())
            i += 1
            time.sleep(0.01)

    args = ['--budget', '2000000', '--set', 'behavior.memory_mb=4']
    code, out, err = run_behavior(bin_path, proc_env, MISSION, tmp_path, args, warp='1', during=states)
    time.sleep(0.3)
    logger.terminate()
    logger.wait()
    assert code == 0, err
    (run_dir / 'behavior.args').write_text(json.dumps(['--mission', str(tmp_path / 'mission.auv')] + args))
    for _ in range(2):
        p = subprocess.run([sys.executable, os.path.join(ROOT, 'script', 'auv-replay'), str(log)],
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stdout + p.stderr
        assert p.stdout.startswith('identical (')


def test_replay_reports_the_first_difference(bin_path, proc_env, lcm_url, tmp_path, run_dir):
    log = run_dir / 'mission.lcmlog'
    logger = subprocess.Popen(['lcm-logger', '-q', '-f', '--lcm-url=' + lcm_url, str(log)])
    time.sleep(0.3)
    code, out, err = run_behavior(bin_path, proc_env, MISSION, tmp_path, ['--budget', '2000000'], warp='5')
    time.sleep(0.3)
    logger.terminate()
    logger.wait()
    assert code == 0, err
    # The same log replayed into a changed mission must not pass as identical.
    changed = tmp_path / 'changed.auv'
    changed.write_text(MISSION.replace('if (n >= 3) leave();', 'if (n >= 4) leave();'))
    (run_dir / 'behavior.args').write_text(json.dumps(['--mission', str(changed), '--budget', '2000000']))
    p = subprocess.run([sys.executable, os.path.join(ROOT, 'script', 'auv-replay'), str(log)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 1
    assert 'first difference at decision' in p.stdout
