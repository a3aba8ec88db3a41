"""Preflight: the configured vehicle's devices, each checked before a dive
(`script/auv-run --preflight`, `make preflight`; docs/preflight.md).

The supervisor starts what a mission would run but the behavior (its plan, its start,
its stop: `Supervisor.start_components`, `Supervisor.stop`), with the simulator when
devices.sim is on; this module listens to the bus, turns the cameras on, and judges
each device on what its messages say and on the messages' own times (utime), never on
how fast this computer is: a sensor is watched for `preflight.window` seconds of its
messages' time. Wall time bounds only the wait for a device that says nothing at all
(`preflight.wait`, generous). The table (check, result, detail) is printed and kept in
the run directory as preflight.txt; the exit status is 0 when every required check
passed, else 1, naming each that failed."""
import ctypes
import difflib
import math
import os
import pathlib
import re
import shutil
import statistics
import threading
import time

import lcm
import auv as auvmsg

import auvtools

PASS, WARN, FAIL = 'pass', 'warn', 'FAIL'

# preflight.<key>: its default (what each is: docs/config/preflight.md). Seconds of message
# time but `wait`, the wall-time bound on the wait for evidence.
SETTINGS = {'window': 2.0, 'wait': 60.0, 'acoustics_window': 6.0, 'surface_depth': 0.5, 'floor_tolerance': 0.5,
            'min_lock': 0.5, 'min_free': 2.0}
# Sections keyed by the devices section's keys (and the logger, the simulator): docs/config/supervisor.md.
DEVICE_KEYED = ('launch', 'realtime', 'nice')
HEARTBEAT_STATES = {0: 'starting', 1: 'ok', 2: 'degraded', 3: 'failed', 4: 'stopping'}
STATE_NAMES = {getattr(auvmsg.arming_t, n): n.lower() for n in ('DISARMED', 'ARMED', 'COUNTDOWN', 'RUNNING', 'ENDED',
                                                                'ABORTED', 'KILLED')}


class Row:
    """One line of the table. A FAIL fails the preflight; a check that only warns
    (docs/preflight.md) gives at worst WARN."""

    def __init__(self, check, result, detail):
        self.check, self.result, self.detail = check, result, detail

    @property
    def failed(self):
        return self.result == FAIL


def table(rows):
    """The table as text: a header, then one row a check, columns aligned."""
    width = max([len('check')] + [len(r.check) for r in rows])
    lines = ['%-*s  %-6s  %s' % (width, 'check', 'result', 'detail')]
    lines += ['%-*s  %-6s  %s' % (width, r.check, r.result, r.detail) for r in rows]
    return '\n'.join(lines)


def verdict(rows):
    failed = [r.check for r in rows if r.failed]
    warned = [r.check for r in rows if r.result == WARN]
    if failed:
        return 1, 'preflight: FAILED: %s' % ', '.join(failed)
    return 0, 'preflight: every required check passed%s' % (
        ' (warnings: %s)' % ', '.join(warned) if warned else '')


# ---------------------------------------------------------------- the configuration
def documented_keys(docs=None):
    """{section: set of keys} from the configuration reference. The sections are those of the
    index in docs/config/README.md ("The sections"); a section's keys are the first column of
    every table headed `key` or `name` (in docs/config/*.md and docs/*.md) under the nearest
    heading that names the section in backticks, and every `section.key` written in backticks
    in docs/config/*.md. The reference is the one list of the keys there are: a key the code reads
    and the reference lacks is a documentation bug, and preflight says so."""
    docs = pathlib.Path(docs or auvtools.ROOT / 'docs')
    ident = re.compile(r'`([a-z_][a-z0-9_]*)`')
    dotted = re.compile(r'`([a-z_][a-z0-9_]*)\.([a-z_][a-z0-9_]*)[^`]*`')

    def tables(page):
        """(the sections the nearest heading names, header cell, row's first cell) of each row."""
        sections, header = [], None
        for line in page.read_text().splitlines():
            if line.startswith('#'):
                sections = ident.findall(line) or sections
                header = None
            elif not line.startswith('|'):
                header = None
            else:
                first = line.strip().strip('|').split('|')[0].strip()
                if header is None:
                    header = first
                elif not set(first) <= set('-: '):
                    yield sections, header, first

    known = {}
    for _, header, first in tables(docs / 'config' / 'README.md'):
        if header == 'section':
            for s in ident.findall(first):
                known[s] = set()
    for page in sorted((docs / 'config').glob('*.md')):
        for s, k in dotted.findall(page.read_text()):
            if s in known:
                known[s].add(k)
    for page in sorted((docs / 'config').glob('*.md')) + sorted(docs.glob('*.md')):
        for sections, header, first in tables(page):
            if header in ('key', 'name'):
                for s in sections:
                    if s in known:
                        known[s].update(ident.findall(first))
    return known


def unknown_keys(cfg, known):
    """The keys of cfg the reference does not list, each with a guess at what was meant."""
    devices = known.get('devices', set()) | {'logger', 'sim'}
    out = []
    for key in cfg:
        section, _, name = key.partition('.')
        allowed = devices if section in DEVICE_KEYED else known.get(section)
        if allowed is None:
            guess = difflib.get_close_matches(section, known, 1)
            out.append('%s (no section %s%s)' % (key, section, '; did you mean %s?' % guess[0] if guess else ''))
        elif name not in allowed:
            guess = difflib.get_close_matches(name, allowed, 1)
            out.append('%s%s' % (key, ' (did you mean %s.%s?)' % (section, guess[0]) if guess else ''))
    return out


def settings(cfg):
    """preflight.<key> values, with their defaults; a bad one is a configuration error."""
    out, bad = {}, []
    for k, default in SETTINGS.items():
        v = cfg.get('preflight.' + k, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            bad.append('preflight.%s = %r: expected a positive number' % (k, v))
            v = default
        out[k] = float(v)
    return out, bad


def check_configuration(config_path, cfg, bad_settings):
    unknown = unknown_keys(cfg, documented_keys())
    if unknown or bad_settings:
        return Row('configuration', FAIL, '; '.join(
            (['unknown key%s: %s' % ('s' if len(unknown) > 1 else '', ', '.join(unknown))] if unknown else [])
            + bad_settings))
    return Row('configuration', PASS, '%s: %d keys evaluated, each one in docs/config' % (config_path, len(cfg)))


def unloadable(config_path, error):
    """--preflight on a configuration that does not evaluate: the one row, and exit 1."""
    first = str(error).splitlines()[0] if str(error) else 'auv-config failed'
    rows = [Row('configuration', FAIL, 'does not evaluate: %s' % first)]
    print(table(rows))
    status, line = verdict(rows)
    print(line)
    return status


# ---------------------------------------------------------------- this computer
def check_disk(run_dir, min_free_gb):
    u = shutil.disk_usage(run_dir)
    detail = '%.1f GB free of %.1f GB under %s (at least %g GB asked)' % (u.free / 1e9, u.total / 1e9, run_dir.parent,
                                                                        min_free_gb)
    return Row('log disk', PASS if u.free >= min_free_gb * 1e9 else FAIL, detail)


class _Timex(ctypes.Structure):
    # struct timex (linux/timex.h): the fields up to status; the rest is padding (the
    # kernel's struct is 208 bytes on 64-bit Linux, ample room left).
    _fields_ = [('modes', ctypes.c_uint), ('offset', ctypes.c_long), ('freq', ctypes.c_long),
                ('maxerror', ctypes.c_long), ('esterror', ctypes.c_long), ('status', ctypes.c_int),
                ('_rest', ctypes.c_byte * 256)]


def clock_synchronized():
    """True when the kernel says the clock is synchronized (NTP, chrony), False when it says it
    is not, None when it cannot be asked. adjtimex with no modes set only reads."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        tx = _Timex()
        state = libc.adjtimex(ctypes.byref(tx))
    except (OSError, AttributeError):
        return None
    if state < 0:
        return None
    return state != 5  # TIME_ERROR: the clock is not synchronized


def check_clock(heartbeat_offsets, warp):
    """The wall clock: not earlier than this build (a computer without a battery-backed clock
    boots in 1970 or at its image's date), synchronized or not, and the processes' clocks
    (heartbeats' utime against the run's clock when heard, for components on another computer)."""
    now = time.time()
    built = os.path.getmtime(auvtools.bin_path('config'))
    stamp = time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime(now))
    if now < built:
        return Row('clock', FAIL, '%s is before this build was made (%s): set the clock' % (
            stamp, time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime(built))))
    sync = clock_synchronized()
    parts = [stamp, {True: 'synchronized', False: 'not synchronized (no NTP)', None: 'synchronization unknown'}[sync]]
    result = PASS if sync else WARN
    if heartbeat_offsets:
        worst = max(heartbeat_offsets, key=lambda kv: abs(kv[1]))
        parts.append('processes within %.0f ms of the run\'s clock' % (abs(worst[1]) / warp * 1e3))
        if abs(worst[1]) / warp > 0.5:
            parts[-1] = '%s is %.1f s off the run\'s clock (another computer\'s clock?)' % (worst[0], worst[1] / warp)
            result = WARN
    return Row('clock', result, ', '.join(parts))


# ---------------------------------------------------------------- the bus
CHANNELS = {'HEARTBEAT': auvmsg.heartbeat_t, 'DVL': auvmsg.dvl_t, 'ALTIMETER': auvmsg.altitude_t,
            'DEPTH': auvmsg.depth_t, 'PING': auvmsg.ping_t, 'DAC_IN': auvmsg.dac_in_t,
            'FRAME_FRONT': auvmsg.frame_event_t, 'FRAME_DOWN': auvmsg.frame_event_t, 'ARMING': auvmsg.arming_t}

FRAMES_KEPT = 10  # a camera's check needs its first frame; the rest would only fill memory


class Listener:
    """What the bus said since it started, by channel: (message, the run's clock when heard)."""

    def __init__(self, url, clock, frames_url=None):
        self.lc = lcm.LCM(auvtools.with_receive_buffer(url, 16 << 20))
        # The cameras' frames travel on a group of their own (docs/running.md).
        frames_url = frames_url or url
        self.frames_lc = lcm.LCM(auvtools.with_receive_buffer(frames_url, 16 << 20)) if frames_url != url else self.lc
        self.clock = clock
        self.lock = threading.Lock()
        self.messages = {c: [] for c in CHANNELS}
        self.bus_time = 0  # the latest utime heard on any channel
        for channel in CHANNELS:
            lc = self.frames_lc if channel.startswith('FRAME_') else self.lc
            lc.subscribe(channel, self.on_message).set_queue_capacity(10000)
        self.running = True
        self.threads = [threading.Thread(target=self.loop, args=(lc,), daemon=True)
                        for lc in {id(self.lc): self.lc, id(self.frames_lc): self.frames_lc}.values()]
        for t in self.threads:
            t.start()

    def loop(self, lc):
        while self.running:
            try:
                lc.handle_timeout(100)
            except Exception:  # noqa: BLE001 -- a malformed message must not end the watch
                pass

    def on_message(self, channel, data):
        try:
            msg = CHANNELS[channel].decode(data)
        except Exception:  # noqa: BLE001 -- not ours, or damaged: not evidence
            return
        with self.lock:
            if not (channel.startswith('FRAME_') and len(self.messages[channel]) >= FRAMES_KEPT):
                self.messages[channel].append((msg, self.clock()))
            self.bus_time = max(self.bus_time, msg.utime)

    def get(self, channel):
        with self.lock:
            return [m for m, _ in self.messages[channel]]

    def heartbeat(self, name):
        """The latest heartbeat of a process by name, or None."""
        with self.lock:
            beats = [m for m, _ in self.messages['HEARTBEAT'] if m.name == name]
        return beats[-1] if beats else None

    def heartbeat_offsets(self):
        with self.lock:
            latest = {}
            for m, heard in self.messages['HEARTBEAT']:
                latest[m.name] = (m.utime - heard) * 1e-6
        return sorted(latest.items())

    def publish(self, channel, msg):
        self.lc.publish(channel, msg.encode())

    def stop(self):
        self.running = False
        for t in self.threads:
            t.join(1)


def status_of(listener, name):
    hb = listener.heartbeat(name)
    if hb is None:
        return 'no heartbeat from %s' % name
    return '%s says %s' % (name, hb.status or HEARTBEAT_STATES.get(hb.state, hb.state))


def span_s(msgs):
    return (msgs[-1].utime - msgs[0].utime) * 1e-6 if len(msgs) > 1 else 0.0


def last_window(msgs, window):
    """The messages of the last window seconds of their own time (what a device said once it
    was up, not while it started)."""
    if not msgs:
        return msgs
    end = msgs[-1].utime - window * 1e6
    return [m for m in msgs if m.utime >= end]


def rate(msgs):
    span = span_s(msgs)
    return (len(msgs) - 1) / span if span > 0 else 0.0


# ---------------------------------------------------------------- the device checks
class Check:
    """A check on what one channel says. decide() gives a Row once the evidence is in (None
    until then); final() gives one at the wall-clock limit with whatever there is."""
    name = channel = process = None

    def __init__(self, cfg, opts):
        self.cfg, self.opts = cfg, opts

    def decide(self, bus):
        msgs = bus.get(self.channel)
        if msgs and span_s(msgs) >= self.opts['window']:
            return self.judge(last_window(msgs, self.opts['window']), bus)
        return None

    def final(self, bus, waited):
        msgs = bus.get(self.channel)
        if msgs:
            return self.judge(last_window(msgs, self.opts['window']), bus)
        return Row(self.name, FAIL, 'no %s message in %.0f s (%s)' % (
            self.channel, waited, status_of(bus, self.process)))

    def judge(self, msgs, bus):
        raise NotImplementedError


class DvlCheck(Check):
    name, channel, process = 'dvl', 'DVL', 'dvl'

    def judge(self, msgs, bus):
        locked = [m for m in msgs if m.bottom_lock]
        share = len(locked) / len(msgs)
        detail = '%d ensembles over %.1f s (%.1f Hz), bottom lock in %d' % (
            len(msgs), span_s(msgs), rate(msgs), len(locked))
        if locked:
            detail += ', altitude %.2f m' % statistics.median(m.altitude for m in locked)
        if msgs[-1].bad_checksums:
            detail += ', %d bad checksums' % msgs[-1].bad_checksums
        if share < self.opts['min_lock']:
            return Row(self.name, FAIL, detail + ': no steady bottom lock (below %d%% of the ensembles)' % (
                self.opts['min_lock'] * 100))
        return Row(self.name, PASS, detail)


class DepthCheck(Check):
    name, channel, process = 'depth', 'DEPTH', 'depth'

    def judge(self, msgs, bus):
        valid = [m for m in msgs if m.valid]
        if not valid:
            return Row(self.name, FAIL, '%d readings, none valid (%s)' % (len(msgs), status_of(bus, 'depth')))
        d = statistics.median(m.depth for m in valid)
        volts = statistics.median(m.volts for m in valid)
        surface = self.cfg.get('depth.a', 0)
        detail = '%.2f m (%.3f V; the surface reading depth.a is %.3f V), %d of %d valid' % (
            d, volts, surface if isinstance(surface, float) else 0, len(valid), len(msgs))
        if abs(d) > self.opts['surface_depth']:
            return Row(self.name, FAIL, detail + ': more than %g m from the surface' % self.opts['surface_depth'])
        return Row(self.name, PASS if len(valid) == len(msgs) else WARN, detail)


class AltimeterCheck(Check):
    name, channel, process = 'altimeter', 'ALTIMETER', 'altimeter'

    def judge(self, msgs, bus):
        ok = [m for m in msgs if m.status == auvmsg.altitude_t.STATUS_OK]
        if len(ok) < len(msgs) / 2:
            return Row(self.name, FAIL, '%d of %d readings without an echo or out of range' % (
                len(msgs) - len(ok), len(msgs)))
        alt = statistics.median(m.altitude for m in ok)
        detail = '%.2f m above the floor, %d of %d readings good' % (alt, len(ok), len(msgs))
        bottom = self.cfg.get('depth.bottom')
        depths = [m.depth for m in bus.get('DEPTH') if m.valid]
        if isinstance(bottom, float) and bottom > 0 and depths:
            floor = statistics.median(depths) + alt
            detail += ', the floor %.2f m deep (depth.bottom %.2f m)' % (floor, bottom)
            if abs(floor - bottom) > self.opts['floor_tolerance']:
                return Row(self.name, WARN, detail + ': not the configured pool?')
        return Row(self.name, PASS, detail)


class AcousticsCheck(Check):
    """Packets come only when the board hears a ping: none in the window is a warning (the
    pinger may be off); a board that is not there fails."""
    name, channel, process = 'acoustics', 'PING', 'acoustics'
    start = None

    def decide(self, bus):
        hb = bus.heartbeat(self.process)
        if hb is not None and hb.state != auvmsg.heartbeat_t.STATE_OK and hb.state != auvmsg.heartbeat_t.STATE_STARTING:
            return Row(self.name, FAIL, status_of(bus, self.process))
        msgs = bus.get(self.channel)
        if msgs:
            return self.judge(msgs, bus)
        if hb is not None and self.start is None:
            self.start = hb.utime
        if self.start is not None and bus.bus_time - self.start >= self.opts['acoustics_window'] * 1e6:
            return Row(self.name, WARN, 'no ping heard in %g s (%s): is the pinger on?' % (
                self.opts['acoustics_window'], status_of(bus, self.process)))
        return None

    def final(self, bus, waited):
        return self.decide(bus) or super().final(bus, waited)

    def judge(self, msgs, bus):
        m = msgs[0]
        detail = 'ping %d heard, %.0f Hz, %d pairs' % (m.sequence, m.frequency, m.n_pairs)
        if not m.valid:
            return Row(self.name, WARN, detail + ', inconsistent (no direction)')
        return Row(self.name, PASS, detail + ', bearing %.0f deg' % (m.bearing * 180 / 3.141592653589793))


class DacCheck(Check):
    name, channel, process = 'dac', 'DAC_IN', 'dac'

    def judge(self, msgs, bus):
        up = [m for m in msgs if m.connected]
        device = self.cfg.get('dac.device', '?')
        if not up:
            return Row(self.name, FAIL, '%s does not answer (%s)' % (device, status_of(bus, self.process)))
        last = up[-1]
        detail = '%s answers, %d of %d reads over %.1f s: %d analog inputs, supply %.2f V, discrete inputs 0x%02x' % (
            device, len(up), len(msgs), span_s(msgs), last.n, last.supply_voltage, last.digital_in & 0xffff)
        return Row(self.name, PASS if len(up) == len(msgs) else WARN, detail)


class ArmingCheck(Check):
    """The switches, the leak sensor and the battery as the arming process reports them on
    ARMING (lib/safety decodes the DAC module's inputs, once, for everyone): meaningful only
    while the module answers, which DAC_IN's `connected` says."""
    channel, process = 'ARMING', 'arming'

    def judge(self, msgs, bus):
        start = msgs[0].utime
        if not any(m.connected for m in bus.get('DAC_IN') if m.utime >= start):
            return Row(self.name, FAIL, 'unknown: the DAC module does not answer (%s)' % status_of(bus, 'dac'))
        return self.judge_inputs(msgs, msgs[-1])

    def judge_inputs(self, msgs, last):
        raise NotImplementedError


class SwitchesCheck(ArmingCheck):
    """The kill and mission switches are states, not faults (the kill pulled is how a vehicle
    is handled): they must be known (read from the module); a warning when a mission started
    now would go at once (the mission switch on and the vehicle armed)."""
    name = 'switches'

    def judge_inputs(self, msgs, last):
        state = STATE_NAMES.get(last.state, str(last.state))
        detail = 'kill switch %s, mission switch %s; arming %s (%s)' % (
            'pulled' if last.kill else 'in', 'on' if last.mission_switch else 'off', state, last.reason)
        armed = (auvmsg.arming_t.ARMED, auvmsg.arming_t.COUNTDOWN, auvmsg.arming_t.RUNNING)
        if last.mission_switch and last.state in armed:
            return Row(self.name, WARN, detail + ': a mission started now counts down and goes at once')
        return Row(self.name, PASS, detail)


class LeakCheck(ArmingCheck):
    name = 'leak'

    def judge_inputs(self, msgs, last):
        wet = [m for m in msgs if m.leak]
        where = 'safety.leak_input DI%d' % int(self.cfg.get('safety.leak_input', 2))
        if wet:
            return Row(self.name, FAIL, 'wet (%s) in %d of %d readings: do not dive' % (where, len(wet), len(msgs)))
        return Row(self.name, PASS, 'dry (%s), %d readings' % (where, len(msgs)))


class BatteryCheck(ArmingCheck):
    name = 'battery'

    def judge_inputs(self, msgs, last):
        volts = [m.battery_voltage for m in msgs if math.isfinite(m.battery_voltage)]
        if not volts:
            return Row(self.name, FAIL, 'not read (safety.battery_channel AI%d)' % int(
                self.cfg.get('safety.battery_channel', 14)))
        v = statistics.median(volts)
        warn, surface = (float(self.cfg.get('safety.' + k, d)) for k, d in (('battery_warn', 14.4),
                                                                             ('battery_surface', 13.6)))
        detail = '%.2f V (the warning level %.2f V, surfacing %.2f V)' % (v, warn, surface)
        if v < surface:
            return Row(self.name, FAIL, detail + ': below the surfacing level, the vehicle does not arm')
        if v < warn:
            return Row(self.name, FAIL, detail + ': below the warning level, charge it before a dive')
        return Row(self.name, PASS, detail)


class ProcessesCheck:
    """Every component the supervisor started is running and heartbeating."""
    name = 'processes'

    def __init__(self, sup):
        self.sup = sup

    def row(self, bus):
        gone, silent, said = [], [], []
        for c in self.sup.comps:
            if not c.alive():
                gone.append('%s (exit %s)' % (c.name, c.proc.returncode if c.proc else '?'))
            elif c.heartbeats:
                hb = bus.heartbeat(c.heartbeat_name)
                if hb is None:
                    silent.append(c.name)
                else:
                    said.append('%s %s' % (c.heartbeat_name, hb.status or HEARTBEAT_STATES.get(hb.state, hb.state)))
        if gone or silent:
            return Row(self.name, FAIL, '; '.join(
                (['exited: ' + ', '.join(gone)] if gone else []) + (['no heartbeat: ' + ', '.join(silent)] if silent
                                                                   else [])))
        return Row(self.name, PASS, ', '.join(said))


class CameraCheck:
    """A camera is turned on as a mission would (CAMERA_CMD), and passes with one frame
    delivered and what the driver granted equal to what was asked (a V4L2 device says it in
    its log: "format WxH FMT granted", "N frames a second granted")."""

    def __init__(self, cfg, name, run_dir):
        self.cfg, self.cam, self.run_dir = cfg, name, run_dir
        self.section = name + 'cam'
        self.name = 'camera ' + name
        self.channel = 'FRAME_' + name.upper()
        self.last_cmd = 0.0

    def key(self, k, default=None):
        return self.cfg.get('%s.%s' % (self.section, k), default)

    def command(self, bus, mode):
        m = auvmsg.camera_cmd_t()
        m.utime = bus.clock()
        m.camera = self.cam
        m.mode = mode
        fps = self.key('fps', 0)
        m.rate = float(fps) if isinstance(fps, float) else 0.0
        m.save = False
        bus.publish('CAMERA_CMD', m)

    def decide(self, bus):
        frames = bus.get(self.channel)
        if not frames:
            if time.monotonic() - self.last_cmd > 0.5:  # until it hears: a command lost at its start
                self.command(bus, auvmsg.camera_cmd_t.MODE_COLOR)
                self.last_cmd = time.monotonic()
            return None
        return self.judge(frames[0], bus)

    def final(self, bus, waited):
        return self.decide(bus) or Row(self.name, FAIL, 'no frame in %.0f s (%s)' % (
            waited, status_of(bus, self.cam)))

    def granted(self):
        """What the camera's log says the driver granted: (width, height, format), rate."""
        path = self.run_dir / (self.cam + '.log')
        text = path.read_text(errors='replace') if path.exists() else ''
        fmt = re.findall(r'format (\d+)x(\d+) (\S+) granted', text)
        fps = re.findall(r'([\d.]+) frames a second granted', text)
        return (tuple(fmt[-1]) if fmt else None), (float(fps[-1]) if fps else None)

    def judge(self, frame, bus):
        source = self.key('source', 'device')
        got = 'frame %d, %dx%d %s' % (frame.sequence, frame.width, frame.height, frame.encoding)
        device = self.key('device', '')
        if source == 'sim' or not str(device).startswith('/dev/'):
            return Row(self.name, PASS, '%s (%s: nothing negotiated)' % (
                got, 'the simulator\'s frames' if source == 'sim' else device))
        fmt, fps = self.granted()
        if fmt is None and not (self.run_dir / (self.cam + '.log')).exists() and self.cfg.get('launch.' + self.section):
            # Started on another computer (launch.<key>): its log is there, not in this run directory.
            return Row(self.name, WARN, '%s; what the driver granted is in %s.log on the computer that runs it '
                       '(launch.%s)' % (got, self.cam, self.section))
        if fmt is None:
            return Row(self.name, FAIL, '%s, but %s.log says nothing of what the driver granted' % (
                got, self.cam))
        w, h, pixfmt = int(fmt[0]), int(fmt[1]), fmt[2]
        asked_w, asked_h = int(self.key('width', 0) or 0), int(self.key('height', 0) or 0)
        asked_fmt, asked_fps = self.key('pixel_format', ''), self.key('fps')
        wrong = []
        if (asked_w and asked_w != w) or (asked_h and asked_h != h):
            wrong.append('size %dx%d asked' % (asked_w, asked_h))
        if asked_fmt and asked_fmt != pixfmt:
            wrong.append('format %s asked' % asked_fmt)
        if isinstance(asked_fps, float) and asked_fps > 0 and (fps is None or abs(fps - asked_fps) > 0.01 * asked_fps):
            wrong.append('%g frames a second asked' % asked_fps)
        detail = '%s: granted %dx%d %s at %s frames a second; %s' % (
            device, w, h, pixfmt, '%g' % fps if fps is not None else '?', got)
        if wrong:
            return Row(self.name, FAIL, detail + ': ' + ', '.join(wrong))
        return Row(self.name, PASS, detail)


# ---------------------------------------------------------------- the run
def device_checks(sup, opts):
    """The checks of the devices the configuration turns on, in the table's order."""
    on = sup.devices
    cfg = sup.cfg
    checks = []
    if on.get('dmm32') or on.get('dac'):
        checks.append(DacCheck(cfg, opts))
    if on.get('arming'):
        checks += [SwitchesCheck(cfg, opts), LeakCheck(cfg, opts), BatteryCheck(cfg, opts)]
    if on.get('depth'):
        checks.append(DepthCheck(cfg, opts))
    if on.get('dvl'):
        checks.append(DvlCheck(cfg, opts))
    if on.get('altimeter'):
        checks.append(AltimeterCheck(cfg, opts))
    if on.get('acoustics'):
        checks.append(AcousticsCheck(cfg, opts))
    for key, name in (('frontcam', 'front'), ('downcam', 'down')):
        if on.get(key):
            checks.append(CameraCheck(cfg, name, sup.run_dir))
    return checks


def observe(checks, bus, wait_s, stopping):
    """Each check's row: as soon as its evidence is in, else after wait_s of wall time with
    what there is. A check that breaks on what it heard fails, saying so, and the rest go on."""
    decided = {}

    def attempt(c, how):
        try:
            return how(c)
        except Exception as e:  # noqa: BLE001 -- a check's own fault must not hide the others
            return Row(c.name, FAIL, 'the check itself failed: %s: %s' % (type(e).__name__, e))

    t0 = time.monotonic()
    while len(decided) < len(checks) and not stopping() and time.monotonic() - t0 <= wait_s:
        for c in checks:
            if c not in decided:
                r = attempt(c, lambda c: c.decide(bus))
                if r is not None:
                    decided[c] = r
        time.sleep(0.02)
    waited = time.monotonic() - t0
    return [decided.get(c) or attempt(c, lambda c: c.final(bus, waited)) for c in checks]


def run(sup, startup_error):
    """--preflight: start the components, check, stop; print the table; 0 or 1."""
    opts, bad = settings(sup.cfg)
    epoch = int(sup.env['AUV_EPOCH_US'])
    warp = sup.a.warp

    def clock():
        return int(epoch + (time.time() * 1e6 - epoch) * warp)

    rows = [check_configuration(sup.a.config, sup.cfg, bad), check_disk(sup.run_dir, opts['min_free'])]
    bus = Listener(sup.url, clock, sup.frames_url)
    try:
        try:
            sup.start_components()
        except startup_error as e:
            rows.append(Row('processes', FAIL, 'the components did not start (status %d): see %s' % (
                e.status, sup.run_dir)))
        else:
            checks = device_checks(sup, opts)  # on sup.cfg: the run's, with the simulator's devices
            device_rows = observe(checks, bus, opts['wait'], lambda: sup.stopping)
            rows.append(ProcessesCheck(sup).row(bus))
            for c in checks:
                if isinstance(c, CameraCheck):
                    c.command(bus, auvmsg.camera_cmd_t.MODE_OFF)
            rows += device_rows
        rows.append(check_clock(bus.heartbeat_offsets(), warp))
    finally:
        sup.stop()
        bus.stop()
    if sup.stopping:
        print('preflight: stopped on %s' % sup.stopping)
        return 130 if sup.stopping == 'SIGINT' else 143
    text = table(rows)
    status, line = verdict(rows)
    print(text)
    print(line)
    (sup.run_dir / 'preflight.txt').write_text(text + '\n' + line + '\n')
    return status
