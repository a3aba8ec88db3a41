"""What the topside console's tests share: a command key, the bridge (script/auv-topside)
as a child process, Debian's chromium driven by playwright, and signing a command as
a stray program on the bus would try to."""
import contextlib
import hashlib
import hmac
import json
import os
import pathlib
import re
import subprocess
import sys
import time
import urllib.request

from runkit import stop_process

ROOT = pathlib.Path(__file__).resolve().parents[2]
CHROMIUM = '/usr/bin/chromium'
CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
                 '--disable-component-update', '--disable-sync', '--no-first-run']


def make_key(directory, text='k' * 8 + '0123456789abcdef0123456789abcdef'):
    """A key file only its owner can read; returns its path."""
    path = pathlib.Path(directory) / 'command.key'
    path.write_text(text + '\n')
    path.chmod(0o600)
    return str(path)


def key_set(key):
    return 'topside.key_file="%s"' % key


class Bridge:
    """script/auv-topside on a port the system chose; stop() ends it."""

    def __init__(self, args, env=None, log_path=None):
        self.out_path = log_path
        self.out = open(log_path, 'w') if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen([sys.executable, str(ROOT / 'script' / 'auv-topside'), '--port', '0'] + list(args),
                                     stdout=subprocess.PIPE, stderr=self.out, text=True, env=env or dict(os.environ))
        deadline = time.monotonic() + 120  # a log is indexed first
        self.url = None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            m = re.search(r' on (http://[\d.]+:\d+/)', line)
            if m:
                self.url = m.group(1)
                break
        if not self.url:
            self.stop()
            raise RuntimeError('auv-topside did not start: %s' % (open(log_path).read() if log_path else ''))

    def stats(self):
        with urllib.request.urlopen(self.url + 'stats', timeout=10) as r:
            return json.loads(r.read())

    def stop(self):
        code = stop_process(self.proc)
        if self.out is not subprocess.DEVNULL:
            self.out.close()
        return code


@contextlib.contextmanager
def browser():
    """Debian's chromium, headless (never a browser playwright downloads)."""
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def command(name, argument='', counter=1, key=None, utime=None):
    """A command_t, signed with key (bytes) as the console signs, or with an HMAC of zeros."""
    import auv
    import topside
    c = auv.command_t()
    c.utime = int(utime if utime is not None else time.time() * 1e6)
    c.name, c.argument, c.counter = name, argument, counter
    msg = topside.command_message(c.utime, name, argument, counter)
    c.hmac = hmac.new(key, msg, hashlib.sha256).digest() if key else bytes(32)
    return c


# Messages as the vehicle's processes publish them, for tests that play the bus.
def state(utime, x):
    import auv
    s = auv.vehicle_state_t()
    s.utime = utime
    s.position = [x, 0.5 * x, -1.0]
    s.velocity = [0.0, 0.0, 0.0]
    s.depth = 1.0
    s.position_valid = s.heading_valid = s.depth_valid = True
    return s


def frame(camera, seq, jpeg):
    import auv
    f = auv.frame_event_t()
    f.utime = int(time.time() * 1e6)
    f.camera, f.sequence, f.width, f.height, f.channels, f.encoding = camera, seq, 640, 480, 3, 'jpeg'
    f.data = jpeg
    f.size = len(jpeg)
    return f


def noise_jpeg(seed=1):
    import cv2
    import numpy as np
    img = np.random.default_rng(seed).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    ok, buf = cv2.imencode('.jpg', img, [cv2.IMWRITE_JPEG_QUALITY, 60])
    assert ok
    return buf.tobytes()
