"""Helpers for the device-process tests: a pseudo-terminal the test writes as the
device, an LCM collector (and a test file's `bus` fixture of one), process runners
(Process, started on a pseudo-terminal by start_on_device; LoggedProcess, the DAC's and
propulsion's), and device-side encoders written here from the protocol documents
(docs/protocols/pd0.md, acoustics.md), independently of the project's lib/ parsers."""
import os
import pathlib
import select
import signal
import struct
import subprocess
import threading
import time

import pytest

from runkit import stop_process


class Device:
    """A pseudo-terminal the test drives as the instrument. The process opens
    `path`, a symlink, so a test can replace the terminal behind it (a device
    that went away and came back)."""

    def __init__(self, directory, name):
        self.path = str(pathlib.Path(directory) / name)
        self.master = None
        self.attach()

    def attach(self):
        import tty
        self.master, slave = os.openpty()
        slave_name = os.ttyname(slave)
        tty.setraw(slave)
        os.close(slave)  # the process opens it by name
        tmp = self.path + '.new'
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(slave_name, tmp)
        os.replace(tmp, self.path)
        os.set_blocking(self.master, False)

    def detach(self):
        os.close(self.master)
        self.master = None

    def write(self, data, chunk=None, pause=0.0):
        chunk = chunk or len(data) or 1
        for i in range(0, len(data), chunk):
            part = data[i:i + chunk]
            while part:
                try:
                    n = os.write(self.master, part)
                    part = part[n:]
                except BlockingIOError:
                    time.sleep(0.001)
            if pause:
                time.sleep(pause)

    def read_until(self, wanted, timeout):
        """Bytes the process wrote to the device, until `wanted` is among them (or timeout)."""
        data = bytearray()
        end = time.monotonic() + timeout
        while wanted not in data and time.monotonic() < end:
            r, _, _ = select.select([self.master], [], [], 0.05)
            if r:
                try:
                    data += os.read(self.master, 4096)
                except (BlockingIOError, OSError):
                    pass
        return bytes(data)

    def close(self):
        if self.master is not None:
            self.detach()


class Collector:
    """Every message of the given channels ({channel: type}), gathered by a thread."""

    def __init__(self, url, channels):
        import lcm
        self.lc = lcm.LCM(url)
        self.types = dict(channels)
        self.msgs = {c: [] for c in channels}
        self.lock = threading.Lock()
        self.subs = [self.lc.subscribe(c, self._on) for c in channels]
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _on(self, channel, data):
        m = self.types[channel].decode(data)
        with self.lock:
            self.msgs[channel].append((time.monotonic(), m))

    def _run(self):
        while not self.stop:
            self.lc.handle_timeout(20)

    def get(self, channel):
        with self.lock:
            return [m for _, m in self.msgs[channel]]

    def timed(self, channel):
        """[(monotonic time of arrival, message)]."""
        with self.lock:
            return list(self.msgs[channel])

    def wait(self, channel, predicate=lambda m: True, timeout=5.0, count=1):
        """The first `count` messages on channel for which predicate holds (all of them), or fewer at timeout."""
        end = time.monotonic() + timeout
        while True:
            got = [m for m in self.get(channel) if predicate(m)]
            if len(got) >= count or time.monotonic() > end:
                return got
            time.sleep(0.01)

    def publish(self, channel, msg):
        self.lc.publish(channel, msg.encode())

    def close(self):
        self.stop = True
        self.thread.join(1)
        for s in self.subs:
            self.lc.unsubscribe(s)


def collector_fixture(channels):
    """A test file's `bus` fixture (bus = collector_fixture({...})): a Collector of channels
    ({channel: type}) for each test, closed after it."""
    @pytest.fixture
    def bus(lcm_url):
        c = Collector(lcm_url, channels)
        yield c
        c.close()
    return bus


class Process:
    """A project process with a configuration text, stopped by SIGTERM."""

    def __init__(self, binary, conf_text, run_dir, env, lcm_url, extra=()):
        self.run_dir = pathlib.Path(run_dir)
        conf = self.run_dir / 'test.conf'
        conf.write_text(conf_text)
        self.out = open(self.run_dir / 'process.out', 'wb')
        self.proc = subprocess.Popen([binary, '--config', str(conf), '--lcm-url', lcm_url] + list(extra),
                                     env=env, stdout=self.out, stderr=subprocess.STDOUT)

    def output(self):
        self.out.flush()
        return (self.run_dir / 'process.out').read_text(errors='replace')

    def errors_log(self):
        p = self.run_dir / 'errors.log'
        return p.read_text(errors='replace') if p.exists() else ''

    def alive(self):
        return self.proc.poll() is None

    def stop(self):
        code = stop_process(self.proc)
        self.out.close()
        return code


def start_on_device(bus, bin_path, name, conf, run_dir, env, lcm_url, device):
    """A Device called `device` in run_dir and the process `name` reading it, configured by
    conf(the device's path), returned (device, process) once the process's first HEARTBEAT
    has come (bus: a Collector of HEARTBEAT): bytes written before it opens the line are lost."""
    dev = Device(run_dir, device)
    proc = Process(bin_path(name), conf(dev.path), run_dir, env, lcm_url)
    bus.wait('HEARTBEAT', lambda h: h.name == name, timeout=5)
    return dev, proc


class LoggedProcess:
    """A project process on a configuration text the test writes (run_dir/<name>.conf), its
    stdout and stderr in one file that log() reads. Unlike Process, stop() does not kill: a
    process still running 5 s after SIGTERM fails the test (subprocess.TimeoutExpired)."""

    def __init__(self, bin_path, name, conf_text, run_dir, env, lcm_url):
        conf = run_dir / ('%s.conf' % name)
        conf.write_text(conf_text)
        self.err = open(run_dir / ('%s.stderr' % name), 'w+')
        self.proc = subprocess.Popen([bin_path(name), '--config', str(conf), '--lcm-url', lcm_url],
                                     env=env, stdout=self.err, stderr=self.err)

    def log(self):
        self.err.flush()
        self.err.seek(0)
        return self.err.read()

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            return self.proc.wait(5)
        return self.proc.returncode


def counters(heartbeat):
    return dict(zip(heartbeat.counter_names, heartbeat.counters))


# ------------------------------------------------------------------ PD0, device side

def pd0_ensemble(number, heading_deg, pitch_deg=0.0, roll_deg=0.0, bt_mm_s=None, bt_range_cm=(0, 0, 0, 0),
                 coord=2, beams=4, rtc=(26, 12, 14, 6, 0, 0, 0)):
    """One Workhorse ensemble: header, fixed leader (59 bytes), variable leader (65),
    bottom track (85) when bt_mm_s is given (None entries = no data, -32768), checksum."""
    fixed = bytearray(59)
    fixed[4], fixed[5] = 0x4B, 0x41  # 600 kHz convex down, 20 degrees
    fixed[8], fixed[9] = beams, 1
    fixed[25] = (coord << 3) | 0x07
    var = bytearray(65)
    struct.pack_into('<HH', var, 0, 0x0080, number & 0xFFFF)
    var[4:11] = bytes(rtc)
    var[11] = (number >> 16) & 0xFF
    struct.pack_into('<Hhh', var, 18, int(round(heading_deg * 100)) % 36000, int(round(pitch_deg * 100)),
                     int(round(roll_deg * 100)))
    blocks = [bytes(fixed), bytes(var)]
    if bt_mm_s is not None:
        bt = bytearray(85)
        struct.pack_into('<H', bt, 0, 0x0600)
        for i in range(4):
            v = bt_mm_s[i]
            struct.pack_into('<h', bt, 24 + 2 * i, -32768 if v is None else int(round(v)))
            struct.pack_into('<H', bt, 16 + 2 * i, bt_range_cm[i] & 0xFFFF)
            bt[77 + i] = (bt_range_cm[i] >> 16) & 0xFF
        blocks.append(bytes(bt))
    n = len(blocks)
    header_len = 6 + 2 * n
    offsets, at = [], header_len
    for b in blocks:
        offsets.append(at)
        at += len(b)
    body = bytearray(b'\x7f\x7f') + struct.pack('<HBB', at + 2, 0, n) + struct.pack('<%dH' % n, *offsets)
    for b in blocks:
        body += b
    body += b'\x00\x00'  # reserved
    return bytes(body) + struct.pack('<H', sum(body) & 0xFFFF)


def pd0_ensembles(data):
    """The ensembles in a byte stream, as bytes (7F 7F, the u16 count, the u16 byte-sum
    checksum after it), by their checksum: bytes that are none are skipped."""
    out, i = [], 0
    while i + 4 <= len(data):
        j = data.find(b'\x7f\x7f', i)
        if j < 0 or j + 4 > len(data):
            break
        n = struct.unpack_from('<H', data, j + 2)[0]
        if j + n + 2 > len(data):
            break
        if sum(data[j:j + n]) & 0xFFFF != struct.unpack_from('<H', data, j + n)[0]:
            i = j + 1
            continue
        out.append(data[j:j + n + 2])
        i = j + n + 2
    return out


def pd0_ensembles_of(path):
    """The ensembles of a capture file (pd0_ensembles)."""
    return pd0_ensembles(pathlib.Path(path).read_bytes())


# ------------------------------------------------------------------ acoustics, device side

def crc16_ccitt(data):
    """CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF), the board's packet CRC: the
    one copy for the tests that write packets and those that check the simulator's."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def acoustics_packet(sequence, frequency, pairs):
    """pairs: [(a, b, tdoa_seconds)] -> the board's packet (docs/protocols/acoustics.md)."""
    payload = struct.pack('<HHB', sequence, frequency, len(pairs))
    for a, b, t in pairs:
        payload += struct.pack('<BBi', a, b, int(round(t * 1e9)))
    head = bytes([1, len(payload)])
    return b'\xa5\x5a' + head + payload + struct.pack('<H', crc16_ccitt(head + payload))
