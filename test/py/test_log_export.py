"""script/auv-log export: a run as MCAP, read back with the mcap package's reader: a
JSON schema per channel, every message that decodes, the frames as
foxglove.CompressedImage holding the JPEG itself, and what does not decode left out."""
import base64
import json
import subprocess
import sys

import lcm

import auv
from topsidekit import ROOT, frame, noise_jpeg, state


def test_export_reads_back(tmp_path):
    log_path = tmp_path / 'mission.lcmlog'
    log = lcm.EventLog(str(log_path), 'w', overwrite=True)
    jpeg = noise_jpeg(2)
    written = {'STATE': [], 'FRAME_DOWN': []}
    for i in range(50):
        s = state(1_000_000 + i * 100_000, i * 0.1)
        s.depth = float('nan') if i == 3 else 1.0  # NaN goes to JSON as null
        log.write_event(2_000_000 + i * 100_000, 'STATE', s.encode())
        written['STATE'].append(s)
        if i % 10 == 0:
            f = frame('down', i, jpeg)
            d = auv.detection_t()
            d.kind, d.score, d.center_px = 'bin', 0.9, [320.0, 240.0]
            d.corners_px = [[0.0, 0.0]] * 4
            d.size_px = [100.0, 60.0]
            d.position_vehicle = d.position_world = [0.0, 0.0, 0.0]
            f.detections, f.n_detections = [d], 1
            log.write_event(2_000_000 + i * 100_000, 'FRAME_DOWN', f.encode())
            written['FRAME_DOWN'].append(f)
    log.write_event(7_000_000, 'STATE', b'\x00' * 12)  # does not decode
    log.close()
    out = tmp_path / 'run.mcap'
    p = subprocess.run([sys.executable, str(ROOT / 'script' / 'auv-log'), 'export', str(log_path), '-o', str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert '1 undecodable left out' in p.stdout

    from mcap.reader import make_reader
    got = {}
    with open(out, 'rb') as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == 'jsonschema' and channel.message_encoding == 'json'
            got.setdefault(channel.topic, []).append((json.loads(schema.data), json.loads(message.data), message))
    assert sorted(got) == ['FRAME_DOWN', 'FRAME_DOWN/image', 'STATE']
    states = got['STATE']
    assert len(states) == 50
    schema = states[0][0]
    assert schema['title'] == 'auv.vehicle_state_t'
    assert schema['properties']['position'] == {'type': 'array', 'items': {'type': ['number', 'null']}}
    assert schema['properties']['position_valid'] == {'type': 'boolean'}
    for (_, m, raw), s in zip(states, written['STATE']):
        assert m['utime'] == s.utime and m['position'] == list(s.position)
        assert raw.publish_time == s.utime * 1000
    assert states[3][1]['depth'] is None
    frames = got['FRAME_DOWN']
    assert len(frames) == 5 and 'data' not in frames[0][1]
    assert frames[0][1]['detections'][0]['kind'] == 'bin'
    assert frames[0][0]['properties']['detections']['items']['title'] == 'auv.detection_t'
    images = got['FRAME_DOWN/image']
    assert images[0][0]['title'] == 'foxglove.CompressedImage'
    for (_, img, _), f in zip(images, written['FRAME_DOWN']):
        assert img['format'] == 'jpeg' and img['frame_id'] == 'down'
        assert base64.b64decode(img['data']) == jpeg
        assert img['timestamp']['sec'] * 10 ** 9 + img['timestamp']['nsec'] == f.utime * 1000
