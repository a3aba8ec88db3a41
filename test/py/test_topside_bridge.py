"""The topside bridge against its clients, on a private bus this test publishes on:
bad input from one page is an error to that page alone; a page that stops reading
loses its oldest messages and its unsent frames, and holds up neither the bridge nor
the other pages; frames reach a page thinned to topside.frame_rate; commands are
signed so the vehicle's lib/command accepts them."""
import asyncio
import json
import socket
import struct
import threading
import time

import lcm
import pytest

import auvtools

import auv
from topsidekit import Bridge, frame, key_set, make_key, noise_jpeg, state


class Page:
    """A WebSocket client in a thread of its own, keeping what it receives."""

    def __init__(self, url):
        self.url = url.replace('http://', 'ws://') + 'ws'
        self.items, self.frames, self.errors = [], [], []
        self.outbox = []
        self.closed = None
        self.lock = threading.RLock()
        self.stop = False
        self.ready = threading.Event()
        self.thread = threading.Thread(target=lambda: asyncio.run(self.run()), daemon=True)
        self.thread.start()
        assert self.ready.wait(20)

    async def run(self):
        import websockets
        async with websockets.connect(self.url, max_size=None) as ws:
            self.ready.set()
            while not self.stop:
                with self.lock:
                    out, self.outbox = self.outbox, []
                for m in out:
                    await ws.send(m)
                try:
                    m = await asyncio.wait_for(ws.recv(), 0.05)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed as e:
                    self.closed = e
                    return
                with self.lock:
                    if isinstance(m, bytes):
                        n = struct.unpack('>I', m[:4])[0]
                        self.frames.append((time.monotonic(), json.loads(m[4:4 + n]), len(m) - 4 - n))
                    else:
                        for it in json.loads(m):
                            (self.errors if it.get('t') == 'error' else self.items).append(it)

    def send(self, text):
        with self.lock:
            self.outbox.append(text)

    def states(self):
        with self.lock:
            return [it for it in self.items if it.get('c') == 'STATE']

    def wait(self, predicate, timeout=30):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if predicate(self):
                    return True
            time.sleep(0.02)
        return False

    def close(self):
        self.stop = True
        self.thread.join(5)


@pytest.fixture
def bridge(tmp_path, lcm_url):
    key = make_key(tmp_path)
    b = Bridge(['--lcm-url', lcm_url, '--set', key_set(key)], log_path=str(tmp_path / 'topside.out'))
    b.key = key
    yield b
    b.stop()


def test_bad_input_is_an_error_to_that_page_alone(bridge, lcm_url):
    bad, good = Page(bridge.url), Page(bridge.url)
    lc = lcm.LCM(lcm_url)
    garbage = ['not json', '[1, 2]', '{"t": 5}', '{"t": "launch"}', '{"t": "command", "name": "self-destruct"}',
               '{"t": "command", "name": "cameras", "argument": "sideways"}', '{"t": "seek", "time": 5}',
               '{"t": "command", "name": "abort", "argument": 7}', '"' + 'x' * 5000 + '"']
    try:
        for g in garbage:
            bad.send(g)
        assert bad.wait(lambda p: len(p.errors) == len(garbage)), bad.errors
        text = ' | '.join(e['error'] for e in bad.errors)
        for what in ('not JSON', 'string "t"', "unknown message type 'launch'", "unknown command 'self-destruct'",
                     "not 'sideways'", 'live, there is no timeline', 'at most 4096'):
            assert what in text, text
        # Both pages still hear the bus; the other page never saw an error.
        for i in range(20):
            lc.publish('STATE', state(1_000_000 + i, float(i)).encode())
            time.sleep(0.01)
        for p in (bad, good):
            assert p.wait(lambda q: any(s['u'] == 1_000_019 for s in q.states())), p.items[-3:]
        assert good.errors == [] and good.closed is None and bad.closed is None
        assert bridge.stats()['bad_inputs'] == len(garbage)
    finally:
        bad.close()
        good.close()


def slow_socket(url):
    """A WebSocket client that opens the connection and then never reads."""
    host, port = url.split('//')[1].rstrip('/').split(':')
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect((host, int(port)))
    s.sendall(b'GET /ws HTTP/1.1\r\nHost: %s\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n'
              b'Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n' % host.encode())
    return s


def test_a_slow_page_loses_its_frames_and_never_slows_the_bridge(bridge, lcm_url):
    import topside
    slow = slow_socket(bridge.url)
    fast = Page(bridge.url)
    lc = lcm.LCM(lcm_url)
    frames_lc = lcm.LCM(auvtools.frames_url(lcm_url))  # where the cameras publish
    jpeg = noise_jpeg()
    assert len(jpeg) > 50_000
    n_states, t0 = 600, time.monotonic()
    try:
        # 60 states a second, both cameras at 15 fps, for 10 s.
        for i in range(n_states):
            lc.publish('STATE', state(1_000_000 + i * 16_667, i * 0.01).encode())
            if i % 4 == 0:
                frames_lc.publish('FRAME_FRONT', frame('front', i // 4, jpeg).encode())
                frames_lc.publish('FRAME_DOWN', frame('down', i // 4, jpeg).encode())
            time.sleep(1 / 60)
        last = 1_000_000 + (n_states - 1) * 16_667
        # The reading page has every state up to the last one published.
        assert fast.wait(lambda p: any(s['u'] == last for s in p.states())), 'the last state never reached the page'
        elapsed = time.monotonic() - t0
        got = {s['u'] for s in fast.states()}
        assert len(got) == n_states
        stats = bridge.stats()
        clients = sorted(stats['clients'], key=lambda c: c['sent_frames'])
        stuck, reading = clients[0], clients[-1]
        # The slow page: a bounded queue, its oldest states and unsent frames dropped.
        assert stuck['queued'] <= topside.STREAM_QUEUE + topside.EVENT_QUEUE + 2, stuck
        assert stuck['dropped_stream'] > 0 and stuck['dropped_frames'] > 0, stuck
        assert reading['dropped_stream'] == 0, reading
        # Frames to the page thinned to topside.frame_rate (5 a second a camera, config/vehicle.conf).
        for cam in ('front', 'down'):
            n = len([f for f in fast.frames if f[1]['m']['camera'] == cam])
            assert 1 <= n <= 5 * elapsed + 2, (cam, n, elapsed)
        assert all(size == len(jpeg) for _, _, size in fast.frames)
    finally:
        slow.close()
        fast.close()


def test_a_command_from_a_page_is_signed_with_the_key(bridge, lcm_url):
    """What the vehicle checks (lib/command), checked here with the console's own layout."""
    import hashlib
    import hmac
    import topside
    heard = []
    lc = lcm.LCM(lcm_url)
    lc.subscribe('COMMAND', lambda ch, data: heard.append(auv.command_t.decode(data)))
    page = Page(bridge.url)
    try:
        page.send(json.dumps({'t': 'command', 'name': 'cameras', 'argument': 'down off'}))
        page.send(json.dumps({'t': 'command', 'name': 'abort', 'argument': ''}))
        end = time.monotonic() + 20
        while len(heard) < 2 and time.monotonic() < end:
            lc.handle_timeout(100)
        assert [(c.name, c.argument) for c in heard] == [('cameras', 'down off'), ('abort', '')]
        key = open(bridge.key, 'rb').read().strip()
        for c in heard:
            want = hmac.new(key, topside.command_message(c.utime, c.name, c.argument, c.counter), hashlib.sha256)
            assert bytes(c.hmac) == want.digest()
        assert heard[1].counter > heard[0].counter > time.time() * 1e6 - 60e6
        assert page.wait(lambda p: [it['name'] for it in p.items if it.get('t') == 'sent'] == ['cameras', 'abort'])
    finally:
        page.close()
