"""The topside console's bridge (script/auv-topside): LCM, live or from a recorded log,
to the page in the browser over one WebSocket, and the operator's commands back,
signed (lib/command's HMAC, SECURITY.md).

Live, one Hub hears the bus (its LCM descriptor in the asyncio loop, no thread) and
fans each message out to every client. Playback gives each client its own Player on
the log, so each page has its own timeline. Messages to a page are JSON batches (a
list of items, several messages a send) and camera frames are binary messages (a
4-byte length, a JSON header, the JPEG). Each client has bounded queues: a client
that reads slowly loses its oldest stream messages and all but its newest frame per
camera, and never holds the bridge up (docs/topside.md)."""
import asyncio
import bisect
import collections
import hashlib
import hmac
import json
import math
import mimetypes
import os
import pathlib
import secrets
import struct
import time

import lcm

import auvtools
import auv as auvmsg

PAGE_DIR = auvtools.ROOT / 'script' / 'topside'
FRAME_CHANNELS = ('FRAME_FRONT', 'FRAME_DOWN')
# Every channel the page shows, with its type (DEPTH is not one: the state has the
# depth, and each message heard costs the bridge). The arming state has a panel waiting:
# when the vehicle-operations issue adds its status message, its channel goes here as
# ARMING (the page shows any message on ARMING field by field; until one comes, "no
# arming state on the bus").
CHANNELS = {
    'STATE': auvmsg.vehicle_state_t, 'HEARTBEAT': auvmsg.heartbeat_t, 'ERROR': auvmsg.log_entry_t,
    'BEHAVIOR_EVENT': auvmsg.behavior_event_t, 'THRUST': auvmsg.thrust_t, 'PING': auvmsg.ping_t,
    'WAYPOINT': auvmsg.waypoint_t, 'DROPPER': auvmsg.dropper_t, 'DROPPER_STATUS': auvmsg.dropper_t,
    'SIM_TRUTH': auvmsg.sim_truth_t, 'COMMAND': auvmsg.command_t,
    'FRAME_FRONT': auvmsg.frame_event_t, 'FRAME_DOWN': auvmsg.frame_event_t,
}
if hasattr(auvmsg, 'arming_t'):
    CHANNELS['ARMING'] = auvmsg.arming_t
# Streams: many a second, only the recent ones matter; a slow client loses the oldest.
STREAM = {'STATE', 'THRUST', 'SIM_TRUTH', 'PING'}
# Fields the page never uses (large, or raw).
SKIP = {'HEARTBEAT': (), 'COMMAND': ('hmac',), 'FRAME_FRONT': ('data',), 'FRAME_DOWN': ('data',)}
# Streams a page needs no faster than this (message time, us): the plots and the
# truth at 10 Hz. STATE is never thinned (the map and the latency).
STREAM_PERIOD_US = {'SIM_TRUTH': 100000, 'THRUST': 100000}
# A page's messages are gathered this long (wall s) into one send: fewer sends, a
# little latency.
COALESCE_S = 0.02
STREAM_QUEUE, EVENT_QUEUE = 300, 2000
HISTORY_S = 60.0
COMMANDS = {'abort': ('',), 'start': ('',), 'cameras': ('on', 'off', 'mission', 'front on', 'front off',
                                                        'front mission', 'down on', 'down off', 'down mission')}
MAX_CLIENT_MESSAGE = 4096


def plain(v):
    """A decoded LCM value as JSON can carry it: nested types as objects, numbers that
    are not finite as null, lcm-gen's boolean arrays (a map) as lists."""
    if hasattr(v, '__slots__'):
        return {k: plain(getattr(v, k)) for k in v.__slots__}
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, (list, tuple, map)):
        return [plain(x) for x in v]
    if isinstance(v, (bytes, bytearray)):
        return v.hex()
    return v


def message_dict(channel, msg):
    skip = SKIP.get(channel, ())
    return {k: plain(getattr(msg, k)) for k in msg.__slots__ if k not in skip}


def utime_of(data):
    """Every project message starts with its int64 utime, after the 8-byte fingerprint."""
    return int.from_bytes(data[8:16], 'big', signed=True) if len(data) >= 16 else None


def frame_packet(channel, msg):
    """A binary message for the page: big-endian header length, JSON header, the JPEG."""
    head = json.dumps({'c': channel, 'u': msg.utime, 'm': message_dict(channel, msg)}).encode()
    return struct.pack('>I', len(head)) + head + bytes(msg.data)


# ---------------------------------------------------------------- commands

def command_message(utime, name, argument, counter):
    """The bytes the HMAC covers (lib/command/command.h, auv_command_message)."""
    n, a = name.encode(), argument.encode()
    return (b'auv-command-1\0' + struct.pack('>q', utime) + struct.pack('>I', len(n)) + n +
            struct.pack('>I', len(a)) + a + struct.pack('>q', counter))


def expand(path):
    return os.path.expanduser(path) if path else path


class Signer:
    """Signs commands with the key in key_file (made, 0600, when it is missing). The
    counter is kept beside the key ("<key>.topside.counter") and starts no lower than
    the wall clock in microseconds, so it rises across sessions even without the file."""

    def __init__(self, key_file, make=True):
        self.key_file = expand(key_file)
        self.key = None
        self.problem = None
        self.made = False
        if not self.key_file:
            self.problem = 'topside.key_file is not set: commands cannot be signed'
            return
        path = pathlib.Path(self.key_file)
        if not path.exists() and make:
            try:
                path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
                fd = os.open(str(path), os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
                os.write(fd, (secrets.token_hex(32) + '\n').encode())
                os.close(fd)
                self.made = True
            except OSError as e:
                self.problem = 'no key: cannot make %s: %s' % (self.key_file, e.strerror)
                return
        try:
            key = path.read_bytes().rstrip(b'\r\n\t ')
        except OSError as e:
            self.problem = 'no key: %s: %s' % (self.key_file, e.strerror)
            return
        if path.stat().st_mode & 0o077:
            self.problem = 'no key: %s is readable by others (chmod 600)' % self.key_file
            return
        if len(key) < 16:
            self.problem = 'no key: %s holds fewer than 16 bytes' % self.key_file
            return
        self.key = key
        self.counter_file = pathlib.Path(self.key_file + '.topside.counter')
        try:
            self.counter = int(self.counter_file.read_text().strip())
        except (OSError, ValueError):
            self.counter = 0

    def sign(self, utime, name, argument):
        """A command_t, signed, with the next counter."""
        self.counter = max(self.counter + 1, int(time.time() * 1e6))
        tmp = self.counter_file.with_suffix('.tmp')
        tmp.write_text('%d\n' % self.counter)
        os.replace(tmp, self.counter_file)
        c = auvmsg.command_t()
        c.utime, c.name, c.argument, c.counter = int(utime), name, argument, self.counter
        c.hmac = hmac.new(self.key, command_message(c.utime, name, argument, c.counter), hashlib.sha256).digest()
        return c


# ---------------------------------------------------------------- clients

class Client:
    """One page: bounded queues and a task that sends them. The newest frame per camera
    replaces an unsent one; a full queue loses its oldest message. Either is counted."""

    def __init__(self, ws):
        self.ws = ws
        self.stream = collections.deque()
        self.events = collections.deque()
        self.frames = {}
        self.first = []  # a snapshot or a seek's minute: sent whole, once, before the queues
        self.wake = asyncio.Event()
        self.dropped_stream = self.dropped_events = self.dropped_frames = 0
        self.sent_frames = 0
        self.player = None
        self.task = asyncio.ensure_future(self.send_loop())

    def push(self, item, stream=False):
        q, limit = (self.stream, STREAM_QUEUE) if stream else (self.events, EVENT_QUEUE)
        if len(q) >= limit:
            q.popleft()
            if stream:
                self.dropped_stream += 1
            else:
                self.dropped_events += 1
        q.append(item)
        self.wake.set()

    def push_batch(self, items):
        """Items sent whole in one message ahead of the queues (bounded by what made them)."""
        self.first.extend(items)
        self.wake.set()

    def push_frame(self, channel, packet):
        if channel in self.frames:
            self.dropped_frames += 1
        self.frames[channel] = packet
        self.wake.set()

    def queued(self):
        return len(self.first) + len(self.stream) + len(self.events) + len(self.frames)

    async def send_loop(self):
        try:
            while True:
                await self.wake.wait()
                await asyncio.sleep(COALESCE_S)
                self.wake.clear()
                while self.first or self.events or self.stream or self.frames:
                    if self.first:
                        items, self.first = self.first, []
                        await self.ws.send('[' + ','.join(items) + ']')
                    if self.events or self.stream:
                        # Events keep their order among themselves, streams among theirs.
                        items = list(self.events) + list(self.stream)
                        self.events.clear()
                        self.stream.clear()
                        await self.ws.send('[' + ','.join(items) + ']')
                    if self.frames:
                        channel = next(iter(self.frames))
                        await self.ws.send(self.frames.pop(channel))
                        self.sent_frames += 1
        except Exception:  # the connection closed: the handler sees it too
            pass

    def error(self, text):
        self.push(json.dumps({'t': 'error', 'error': text}))

    def stats(self):
        return {'queued': self.queued(), 'dropped_stream': self.dropped_stream, 'dropped_events': self.dropped_events,
                'dropped_frames': self.dropped_frames, 'sent_frames': self.sent_frames}


def bus_item(channel, msg):
    return json.dumps({'c': channel, 'u': msg.utime, 'm': message_dict(channel, msg)}, separators=(',', ':'))


class Thinner:
    """At most rate frames a wall second per camera for the browser."""

    def __init__(self, rate):
        self.period = 1.0 / rate if rate > 0 else 0.0
        self.last = {}

    def due(self, channel):
        now = time.monotonic()
        if now - self.last.get(channel, -1e9) < self.period:
            return False
        self.last[channel] = now
        return True


class Health:
    """Per process (heartbeat name): restarts (a new pid), CPU (the heartbeat's cpu_us
    over its uptime since the previous heartbeat), added to the heartbeat's item."""

    def __init__(self):
        self.seen = {}

    def annotate(self, hb, item):
        c = dict(zip(hb.counter_names, hb.counters))
        prev = self.seen.get(hb.name)
        restarts = 0
        cpu = None
        if prev:
            restarts = prev['restarts'] + (1 if prev['pid'] != hb.pid else 0)
            if prev['pid'] == hb.pid and 'cpu_us' in c and hb.uptime_us > prev['uptime']:
                cpu = 100.0 * (c['cpu_us'] - prev['cpu']) / (hb.uptime_us - prev['uptime'])
            elif prev['pid'] == hb.pid:
                cpu = prev.get('cpu_percent')
        self.seen[hb.name] = {'pid': hb.pid, 'restarts': restarts, 'uptime': hb.uptime_us,
                              'cpu': c.get('cpu_us', 0), 'cpu_percent': cpu}
        item['restarts'] = restarts
        item['cpu_percent'] = cpu


class Feed:
    """Turns (channel, bytes) into page items, remembering what a page that connects
    later needs: the last minute of streams, the track, each process's last heartbeat,
    recent errors and events, the latest frame per camera."""

    def __init__(self, frame_rate):
        self.thin = Thinner(frame_rate)
        self.health = Health()
        self.last_stream = {}
        self.reset()
        self.undecodable = 0

    def reset(self):
        self.history = collections.deque()   # (utime, item) of streams, HISTORY_S
        self.track = []                      # [utime, x, y, z] every 0.5 s of message time
        self.truth_track = []
        self.heartbeats = {}
        self.events = collections.deque(maxlen=300)
        self.errors = collections.deque(maxlen=200)
        self.latest = {}                     # channel -> item: WAYPOINT, ARMING, DROPPER_STATUS, queue
        self.frames = {}
        self.now = None
        self.first = None                    # the first message time heard: the page's t = 0

    def take(self, channel, data, thin=True):
        """[(kind, payload)]: kind 'stream' / 'event' with a JSON text, 'frame' with a packet."""
        t = CHANNELS.get(channel)
        if t is None:
            return []
        if channel in FRAME_CHANNELS and thin and not self.thin.due(channel):
            return []
        period = STREAM_PERIOD_US.get(channel) if thin else None
        if period:
            u, last = utime_of(data), self.last_stream.get(channel)
            if u is not None and last is not None and 0 <= u - last < period:
                return []
            self.last_stream[channel] = u
        try:
            msg = t.decode(data)
        except Exception:
            self.undecodable += 1
            return []
        if channel in ('STATE', 'HEARTBEAT') and (self.now is None or msg.utime > self.now):
            self.now = msg.utime
            if self.first is None:
                self.first = msg.utime
        if channel in FRAME_CHANNELS:
            packet = frame_packet(channel, msg)
            self.frames[channel] = packet
            return [('frame', packet)]
        if channel == 'HEARTBEAT':
            d = message_dict(channel, msg)
            self.health.annotate(msg, d)
            item = json.dumps({'c': channel, 'u': msg.utime, 'm': d}, separators=(',', ':'))
            self.heartbeats[msg.name] = item
            return [('event', item)]
        item = bus_item(channel, msg)
        if channel in STREAM:
            self.history.append((msg.utime, item))
            while self.history and self.history[0][0] < msg.utime - HISTORY_S * 1e6:
                self.history.popleft()
            if channel in ('STATE', 'SIM_TRUTH'):
                track = self.track if channel == 'STATE' else self.truth_track
                if not track or msg.utime - track[-1][0] >= 500000:
                    track.append([msg.utime, plain(msg.position[0]), plain(msg.position[1]), plain(msg.position[2])])
            return [('stream', item)]
        if channel == 'ERROR':
            self.errors.append(item)
        elif channel == 'BEHAVIOR_EVENT':
            self.events.append(item)
        else:
            self.latest[channel] = item
        return [('event', item)]

    def snapshot(self):
        """Items for a page that just connected, oldest first."""
        items = list(self.heartbeats.values()) + list(self.errors) + list(self.events) + \
            list(self.latest.values()) + [i for _, i in self.history]
        return items, list(self.frames.items())


def send_snapshot(client, feed):
    items, frames = feed.snapshot()
    client.push_batch([json.dumps({'t': 'track', 'track': feed.track, 'truth': feed.truth_track})] + items)
    for ch, packet in frames:
        client.push_frame(ch, packet)


# ---------------------------------------------------------------- live

class Hub:
    """The live bus: its LCM and the camera frames' group (auvtools.frames_url), one Feed,
    every client."""

    def __init__(self, url, frame_rate, signer, frames_url=None):
        self.lc = lcm.LCM(url)
        frames_url = frames_url or auvtools.frames_url(url)
        self.frames_lc = lcm.LCM(frames_url) if frames_url != url else self.lc
        self.feed = Feed(frame_rate)
        self.clients = set()
        self.signer = signer
        self.handled = 0
        self.counts = {}
        for ch in CHANNELS:
            (self.frames_lc if ch in FRAME_CHANNELS else self.lc).subscribe(ch, self.on_message).set_queue_capacity(1000)

    def attach(self, loop):
        for lc in [self.lc] if self.frames_lc is self.lc else [self.lc, self.frames_lc]:
            loop.add_reader(lc.fileno(), lambda lc=lc: self.readable(lc))

    def readable(self, lc):
        for _ in range(200):
            if lc.handle_timeout(0) <= 0:
                break

    def on_message(self, channel, data):
        self.handled += 1
        self.counts[channel] = self.counts.get(channel, 0) + 1
        for kind, payload in self.feed.take(channel, data):
            for c in self.clients:
                if kind == 'frame':
                    c.push_frame(channel, payload)
                else:
                    c.push(payload, stream=kind == 'stream')

    def command(self, client, name, argument):
        if self.signer.key is None:
            client.error('command not sent: %s' % self.signer.problem)
            return
        utime = self.feed.now if self.feed.now is not None else int(time.time() * 1e6)
        c = self.signer.sign(utime, name, argument)
        self.lc.publish('COMMAND', c.encode())
        client.push(json.dumps({'t': 'sent', 'name': name, 'argument': argument, 'counter': c.counter}))


# ---------------------------------------------------------------- playback

class LogIndex:
    """A recorded run, read once: its span in message time, and where each STATE is."""

    def __init__(self, path):
        self.path = str(path)
        self.utimes, self.offsets = [], []
        self.track = []
        self.truth_track = []
        log = lcm.EventLog(self.path, 'r')
        first = last = None
        while True:
            offset = log.tell()
            e = log.read_next_event()
            if e is None:
                break
            if e.channel not in ('STATE', 'SIM_TRUTH'):
                continue
            u = utime_of(e.data)
            if u is None:
                continue
            try:
                m = CHANNELS[e.channel].decode(e.data)
            except Exception:
                continue
            if e.channel == 'STATE':
                if self.utimes and u < self.utimes[-1]:
                    continue  # out of order: the index stays sorted
                self.utimes.append(u)
                self.offsets.append(offset)
                track = self.track
            else:
                track = self.truth_track
            if not track or u - track[-1][0] >= 500000:
                track.append([u, plain(m.position[0]), plain(m.position[1]), plain(m.position[2])])
            first = u if first is None else min(first, u)
            last = u if last is None else max(last, u)
        log.close()
        self.start = first or 0
        self.end = last or 0

    def offset_before(self, utime):
        """The offset of the last STATE at or before utime (the log's start when none)."""
        i = bisect.bisect_right(self.utimes, utime) - 1
        return self.offsets[i] if i >= 0 else 0


class Player:
    """One page's playback: reads the log from where the page put it, at its speed, in
    message time."""

    def __init__(self, index, client, frame_rate):
        self.index, self.client = index, client
        self.log = lcm.EventLog(index.path, 'r')
        self.feed = Feed(frame_rate)
        self.playing = False
        self.speed = 1.0
        self.t = index.start             # message time shown
        self.anchor = (time.monotonic(), self.t)
        self.pending = None              # an event read but not yet due
        self.task = asyncio.ensure_future(self.run())

    def status(self):
        self.client.push(json.dumps({'t': 'playback', 'playing': self.playing, 'speed': self.speed, 'time': self.t,
                                     'start': self.index.start, 'end': self.index.end}))

    def play(self, on):
        self.playing = on
        self.anchor = (time.monotonic(), self.t)
        self.status()

    def set_speed(self, speed):
        self.speed = speed
        self.anchor = (time.monotonic(), self.t)
        self.status()

    def seek(self, utime):
        """The page starts again at utime: the minute before it is sent at once (the
        plots' history; of the frames only the last), then playing goes on from there."""
        utime = min(max(utime, self.index.start), self.index.end)
        self.log.seek(self.index.offset_before(utime - HISTORY_S * 1e6))
        self.feed.reset()
        self.pending = None
        self.client.stream.clear()
        self.client.events.clear()
        self.client.frames.clear()  # (an unsent batch stays: the page reads the reset after it)
        items = [json.dumps({'t': 'reset', 'time': utime}),
                 json.dumps({'t': 'track', 'track': [p for p in self.index.track if p[0] <= utime],
                             'truth': [p for p in self.index.truth_track if p[0] <= utime]})]
        frames = {}
        while True:
            e = self.log.read_next_event()
            if e is None:
                break
            u = utime_of(e.data)
            if u is not None and u > utime and self.index.start <= u <= self.index.end:
                self.pending = e
                break
            for kind, payload in self.feed.take(e.channel, e.data, thin=False):
                if kind == 'frame':
                    frames[e.channel] = payload
                else:
                    items.append(payload)
        self.client.push_batch(items)  # the whole minute, past the stream bound, once
        for ch, packet in frames.items():
            self.client.push_frame(ch, packet)
        self.t = utime
        self.anchor = (time.monotonic(), self.t)
        self.status()

    async def run(self):
        self.seek(self.index.start)
        last_status = 0.0
        while True:
            if not self.playing:
                await asyncio.sleep(0.05)
                continue
            now = time.monotonic()
            target = self.anchor[1] + (now - self.anchor[0]) * self.speed * 1e6
            sent = 0
            while sent < 500:
                e = self.pending or self.log.read_next_event()
                self.pending = None
                if e is None:
                    self.t = self.index.end
                    self.play(False)
                    break
                u = utime_of(e.data)
                inside = u is not None and self.index.start <= u <= self.index.end
                if inside and u > target:
                    self.pending = e
                    break
                if inside:
                    self.t = max(self.t, u)
                for kind, payload in self.feed.take(e.channel, e.data):
                    if kind == 'frame':
                        self.client.push_frame(e.channel, payload)
                    else:
                        self.client.push(payload, stream=kind == 'stream')
                sent += 1
            if self.playing:
                self.t = max(self.t, min(target, self.index.end))
            if now - last_status > 0.25:
                last_status = now
                self.client.push(json.dumps({'t': 'time', 'time': self.t}))
            await asyncio.sleep(0.02)

    def close(self):
        self.task.cancel()
        self.log.close()


# ---------------------------------------------------------------- the server

def pool_of(cfg):
    """What the map draws from the configuration."""
    keys = ('pool.min_corner', 'pool.size', 'pool.bins', 'pool.pinger', 'pool.depth')
    return {k.split('.', 1)[1]: plain(cfg.get(k)) for k in keys}


class Server:
    def __init__(self, cfg, url=None, log=None, frame_rate=5.0, signer=None, mode_name='', frames_url=None):
        self.cfg = cfg
        self.frame_rate = frame_rate
        self.signer = signer
        self.log_index = LogIndex(log) if log else None
        self.hub = None if log else Hub(url, frame_rate, signer, frames_url)
        self.clients = set()
        self.mode_name = mode_name
        self.bad_inputs = 0

    def hello(self):
        h = {'t': 'hello', 'mode': 'playback' if self.log_index else 'live', 'name': self.mode_name,
             'pool': pool_of(self.cfg), 'commands': bool(self.signer and self.signer.key),
             'command_problem': self.signer.problem if self.signer else 'playback',
             'frame_rate': self.frame_rate, 'arming_channel': 'ARMING', 'arming_known': 'ARMING' in CHANNELS}
        if self.log_index:
            h['start'], h['end'] = self.log_index.start, self.log_index.end
            h['t0'] = self.log_index.start
        else:
            h['t0'] = self.hub.feed.first
        return json.dumps(h)

    def stats(self):
        return {'mode': 'playback' if self.log_index else 'live',
                'handled': self.hub.handled if self.hub else None,
                'counts': self.hub.counts if self.hub else None,
                'bad_inputs': self.bad_inputs,
                'clients': [c.stats() for c in self.clients]}

    async def http(self, connection, request):
        """Static files of the page, and /stats; the WebSocket is /ws."""
        path = request.path.split('?', 1)[0]
        if path == '/ws':
            return None
        if path == '/favicon.ico':
            return connection.respond(204, '')
        if path == '/stats':
            r = connection.respond(200, json.dumps(self.stats()))
            del r.headers['Content-Type']
            r.headers['Content-Type'] = 'application/json'
            return r
        name = 'index.html' if path in ('/', '') else path.lstrip('/')
        f = (PAGE_DIR / name).resolve()
        if PAGE_DIR.resolve() not in f.parents or not f.is_file():
            return connection.respond(404, 'not found: %s\n' % path)
        from websockets.datastructures import Headers
        from websockets.http11 import Response
        body = f.read_bytes()
        return Response(200, 'OK', Headers([
            ('Content-Type', mimetypes.guess_type(str(f))[0] or 'application/octet-stream'),
            ('Content-Length', str(len(body))), ('Cache-Control', 'no-cache')]), body)

    async def handler(self, ws):
        client = Client(ws)
        self.clients.add(client)
        client.push_batch([self.hello()])
        if self.hub:
            self.hub.clients.add(client)
            send_snapshot(client, self.hub.feed)
        else:
            client.player = Player(self.log_index, client, self.frame_rate)
        try:
            async for text in ws:
                self.on_input(client, text)
        except Exception:
            pass
        finally:
            self.clients.discard(client)
            if self.hub:
                self.hub.clients.discard(client)
            if client.player:
                client.player.close()
            client.task.cancel()

    def on_input(self, client, text):
        """One message from a page. Anything wrong is an error to that page alone."""
        try:
            if isinstance(text, bytes):
                raise ValueError('binary messages are not understood')
            if len(text) > MAX_CLIENT_MESSAGE:
                raise ValueError('a message of %d characters (at most %d)' % (len(text), MAX_CLIENT_MESSAGE))
            try:
                m = json.loads(text)
            except json.JSONDecodeError as e:
                raise ValueError('not JSON: %s' % e)
            if not isinstance(m, dict) or not isinstance(m.get('t'), str):
                raise ValueError('expected an object with a string "t"')
            t = m['t']
            if t == 'command':
                name, arg = m.get('name'), m.get('argument', '')
                if name not in COMMANDS:
                    raise ValueError('unknown command %r (known: %s)' % (name, ', '.join(sorted(COMMANDS))))
                if arg not in COMMANDS[name]:
                    raise ValueError('command %s takes %s, not %r' % (name, ' or '.join(repr(a) for a in COMMANDS[name]),
                                                                      arg))
                if not self.hub:
                    raise ValueError('this is a playback: there is no vehicle to command')
                self.hub.command(client, name, arg)
            elif t in ('play', 'pause', 'seek', 'speed'):
                if not client.player:
                    raise ValueError('%s: live, there is no timeline' % t)
                if t == 'play':
                    client.player.play(True)
                elif t == 'pause':
                    client.player.play(False)
                else:
                    v = m.get('time' if t == 'seek' else 'value')
                    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                        raise ValueError('%s needs a finite number, not %r' % (t, v))
                    if t == 'seek':
                        client.player.seek(int(v))
                    elif not 0.05 <= v <= 100:
                        raise ValueError('speed %g: from 0.05 to 100' % v)
                    else:
                        client.player.set_speed(float(v))
            else:
                raise ValueError('unknown message type %r' % t)
        except ValueError as e:
            self.bad_inputs += 1
            client.error(str(e))


async def serve(server, host, port, ready=None):
    import websockets.asyncio.server as wss
    loop = asyncio.get_running_loop()
    if server.hub:
        server.hub.attach(loop)
    async with wss.serve(server.handler, host, port, process_request=server.http, compression=None,
                         max_size=MAX_CLIENT_MESSAGE * 4, write_limit=256 * 1024) as ws_server:
        if ready:
            ready(ws_server)
        await asyncio.Future()
