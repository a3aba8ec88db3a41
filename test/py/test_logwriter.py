"""auv-logwriter merging two loggers' FIFOs (the bus's and the camera frames' group,
docs/running.md) into one LCM log: whole events, in the order of their timestamps, each
FIFO's own order kept, renumbered; bytes that are not an event are reported and skipped."""
import os
import signal
import struct
import subprocess
import time

import lcm

SYNC = 0xEDA1DA01


def event(number, timestamp, channel, data):
    """One event as lcm-logger writes it (LCM's log format)."""
    ch = channel.encode()
    return struct.pack('>IqqII', SYNC, number, timestamp, len(ch), len(data)) + ch + data


def test_two_fifos_make_one_log_in_time_order(bin_path, run_dir, proc_env, lcm_url):
    bus_fifo, frames_fifo, out = run_dir / 'bus.fifo', run_dir / 'frames.fifo', run_dir / 'mission.lcmlog'
    p = subprocess.Popen([bin_path('logwriter'), '--fifo', str(bus_fifo), '--fifo', str(frames_fifo),
                          '--out', str(out), '--lcm-url', lcm_url], env=proc_env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 60
        while not (bus_fifo.exists() and frames_fifo.exists()) and time.time() < deadline:
            time.sleep(0.05)
        # Stamped ahead of the wall clock, so that no event is old enough to go before the other
        # FIFO has one to compare with, however slowly this machine runs the test; at the end
        # (SIGTERM) the writer writes what it holds.
        now = int(time.time() * 1e6) + 60_000_000
        bus = [event(i, now + t, 'STATE', bytes([i]) * 20) for i, t in enumerate((1000, 3000, 5000, 9000))]
        frames = [event(i, now + t, 'FRAME_DOWN', bytes([100 + i]) * 70000) for i, t in enumerate((2000, 4000, 8000))]
        with open(bus_fifo, 'wb') as b, open(frames_fifo, 'wb') as f:
            # The frames' logger flushes first and in pieces, with bytes that are no event
            # between two of its events; the bus's comes later, all at once.
            f.write(frames[0][:30000])
            f.flush()
            time.sleep(0.2)
            f.write(frames[0][30000:] + frames[1] + b'not an event' + frames[2])
            f.flush()
            time.sleep(0.2)
            b.write(b''.join(bus))
            b.flush()
            time.sleep(0.5)
        p.send_signal(signal.SIGTERM)
        output, _ = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, output
    got = [(e.eventnum, e.timestamp - now, e.channel, e.data) for e in lcm.EventLog(str(out), 'r')]
    assert [g[0] for g in got] == list(range(7))
    assert [(g[1], g[2]) for g in got] == [(1000, 'STATE'), (2000, 'FRAME_DOWN'), (3000, 'STATE'), (4000, 'FRAME_DOWN'),
                                           (5000, 'STATE'), (8000, 'FRAME_DOWN'), (9000, 'STATE')]
    assert [g[3] for g in got if g[2] == 'FRAME_DOWN'] == [bytes([100 + i]) * 70000 for i in range(3)]
    errors = output + ((run_dir / 'errors.log').read_text() if (run_dir / 'errors.log').exists() else '')
    assert 'frames.fifo' in errors and 'not an LCM event' in errors, errors
