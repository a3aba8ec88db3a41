"""An LCM bus for tests: collects every message of the channels it is told about, each with the
monotonic time it arrived, in a thread of its own (lcm handles only there). Camera frames
(FRAME_*, SIM_FRAME_*) are heard and published on the frames' group, as the processes do
(docs/running.md, The frames' group)."""
import select
import threading
import time

import lcm

import auvtools


def is_frame_channel(channel):
    return channel.startswith(('FRAME_', 'SIM_FRAME_'))


def listening(url):
    """url with the receive buffer the vehicle's processes ask for (lib/proc, 8 MB): a test's
    listener is a Python thread, and on a loaded machine the kernel's default buffer overflows
    before it is scheduled, so messages the test judges on were lost to it, not to the system."""
    return auvtools.with_receive_buffer(url)


class Bus:
    def __init__(self, url, channels):
        """channels: {name: lcm type}."""
        self.lc = lcm.LCM(listening(url))
        frames_url = auvtools.frames_url(url)
        self.frames_lc = lcm.LCM(listening(frames_url)) if frames_url != url else self.lc
        self._types = dict(channels)
        self._msgs = {name: [] for name in channels}
        self._lock = threading.Lock()
        self._subs = [(self._lc_of(name), self._lc_of(name).subscribe(name, self._on)) for name in channels]
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _on(self, channel, data):
        t = time.monotonic()
        m = self._types[channel].decode(data)
        with self._lock:
            self._msgs[channel].append((t, m))

    def _lc_of(self, channel):
        return self.frames_lc if is_frame_channel(channel) else self.lc

    def _run(self):
        lcs = [self.lc] if self.frames_lc is self.lc else [self.lc, self.frames_lc]
        while not self._stop:
            ready, _, _ = select.select([lc.fileno() for lc in lcs], [], [], 0.02)
            for lc in lcs:
                if lc.fileno() in ready:
                    lc.handle_timeout(0)

    def publish(self, channel, msg):
        self._lc_of(channel).publish(channel, msg.encode())

    def timed(self, channel):
        """[(arrival monotonic time, message), ...]"""
        with self._lock:
            return list(self._msgs[channel])

    def all(self, channel):
        return [m for _, m in self.timed(channel)]

    def count(self, channel):
        with self._lock:
            return len(self._msgs[channel])

    def wait(self, channel, predicate=lambda m: True, timeout=5.0, start=0):
        """The first (time, message) at index >= start for which predicate holds, or None."""
        end = time.monotonic() + timeout
        seen = start
        while True:
            msgs = self.timed(channel)
            for t, m in msgs[seen:]:
                if predicate(m):
                    return t, m
            seen = max(seen, len(msgs))
            if time.monotonic() > end:
                return None
            time.sleep(0.005)

    def close(self):
        self._stop = True
        self._thread.join(1)
        for lc, s in self._subs:
            lc.unsubscribe(s)
