"""The operator's commands end to end in the processes that act on them: the behavior
waits for a signed start (behavior.wait_for_start) and refuses an unsigned or replayed
one; the camera obeys a signed cameras off / mission over the mission's CAMERA_CMD and
refuses an unsigned one. Every refusal is in the error log. (Abort: test_topside.py.)"""
import subprocess
import time

from auv import behavior_event_t, camera_cmd_t, frame_event_t, heartbeat_t, log_entry_t
from bus import Bus
from test_camera import awake, frames, start_camera, stop_process  # noqa: F401 (frames: a fixture)
from test_camera import command as camera_command
from topsidekit import command, key_set, make_key

KEY = 'k' * 8 + '0123456789abcdef0123456789abcdef'


def refusals(bus, process, word):
    return [e for e in bus.all('ERROR') if e.process == process and 'refused' in e.message and word in e.message]


def test_a_mission_waits_for_a_signed_start(bin_path, proc_env, lcm_url, tmp_path):
    key = make_key(tmp_path, KEY)
    mission = tmp_path / 'm.auv'
    mission.write_text('behavior Short { real n = 0; method onThink(robot, t) { n += 1; if (n >= 3) leave(); }\n'
                       '  method toString() { return "Short"; } }\nmain() { queueBehavior(new Short()); }\n')
    bus = Bus(lcm_url, {'BEHAVIOR_EVENT': behavior_event_t, 'ERROR': log_entry_t, 'HEARTBEAT': heartbeat_t})
    p = subprocess.Popen([bin_path('behavior'), '--mission', str(mission), '--set', 'behavior.wait_for_start="yes"',
                          '--set', key_set(key)], env=dict(proc_env, AUV_WARP='5'),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert bus.wait('HEARTBEAT', lambda h: h.name == 'behavior', timeout=10)
        time.sleep(1.0)  # 5 s of mission time: ticks, but no start
        assert not [e for e in bus.all('BEHAVIOR_EVENT') if e.kind == 'mission_start']
        assert p.poll() is None
        bus.publish('COMMAND', command('start', counter=10))  # unsigned
        assert bus.wait('ERROR', lambda e: 'refused "start"' in e.message and 'HMAC' in e.message, timeout=10)
        signed = command('start', counter=11, key=KEY.encode())
        bus.publish('COMMAND', signed)
        assert bus.wait('BEHAVIOR_EVENT', lambda e: e.kind == 'mission_start', timeout=10)
        assert bus.wait('BEHAVIOR_EVENT', lambda e: e.kind == 'command' and 'starting the mission' in e.text)
        bus.publish('COMMAND', signed)  # the same again: a replay
        assert bus.wait('ERROR', lambda e: 'refused "start"' in e.message and 'replayed' in e.message, timeout=10)
        out, err = p.communicate(timeout=30)
        assert p.returncode == 0, err
        assert [e.kind for e in bus.all('BEHAVIOR_EVENT')].count('mission_start') == 1
        assert len(refusals(bus, 'behavior', '"start"')) == 2
        assert (tmp_path / 'command.key.behavior.counter').read_text().strip() == '11'
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
        bus.close()


def test_the_operator_turns_a_camera_off_over_the_mission(bin_path, run_dir, proc_env, lcm_url, frames, tmp_path):
    folder, _ = frames
    key = make_key(tmp_path, KEY)
    bus = Bus(lcm_url, {'FRAME_FRONT': frame_event_t, 'HEARTBEAT': heartbeat_t, 'ERROR': log_entry_t})
    p = start_camera(bin_path, run_dir, proc_env, lcm_url, 'front',
                     'device = "%s";\nfps = 10;\n}\ntopside {\nkey_file = "%s";\n' % (folder, key))  # frontcam, then a topside section
    try:
        awake(bus, 'front')
        camera_command(bus, 'front', camera_cmd_t.MODE_COLOR, 20)
        assert bus.wait('FRAME_FRONT', lambda m: m.sequence >= 3, timeout=10)
        bus.publish('COMMAND', command('cameras', 'off', counter=20, key=KEY.encode()))
        assert bus.wait('HEARTBEAT', lambda h: h.name == 'front' and h.status == 'sleeping', timeout=10)
        n = bus.count('FRAME_FRONT')
        camera_command(bus, 'front', camera_cmd_t.MODE_COLOR, 20)  # the mission restates its wish
        time.sleep(1.0)
        assert bus.count('FRAME_FRONT') <= n + 1, 'frames while the operator has the camera off'
        bus.publish('COMMAND', command('cameras', 'mission', counter=21))  # unsigned: refused
        assert bus.wait('ERROR', lambda e: 'refused "cameras mission"' in e.message, timeout=10)
        time.sleep(0.5)
        assert bus.count('FRAME_FRONT') <= n + 1
        bus.publish('COMMAND', command('cameras', 'down on', counter=22, key=KEY.encode()))  # the other camera's
        bus.publish('COMMAND', command('cameras', 'front mission', counter=23, key=KEY.encode()))
        assert bus.wait('FRAME_FRONT', lambda m: True, timeout=10, start=n + 1), 'the mission has the camera again'
        assert len(refusals(bus, 'front', 'cameras')) == 1
    finally:
        assert stop_process(p) == 0
        bus.close()
