"""The independent Modbus peer (modbus_peer.py, pymodbus) as a child process, and what it saw."""
import json
import os
import pathlib
import pty
import socket
import subprocess
import sys
import threading
import time
import tty

HERE = pathlib.Path(__file__).resolve().parent


def free_port():
    s = socket.socket()
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def signed(reg):
    return reg - 65536 if reg >= 32768 else reg


class Peer:
    """modbus_peer.py serving the DAC's map; .writes() are the requests it received."""

    def __init__(self, tcp_port=None, rtu=None, ai=(), supply=33.0, baud=115200, di=1):
        argv = [sys.executable, str(HERE / 'modbus_peer.py'), '--supply', str(supply), '--di', str(di)]
        argv += ['--tcp', str(tcp_port)] if tcp_port else ['--rtu', rtu, '--baud', str(baud)]
        for ch, v in ai:
            argv += ['--ai', '%d=%g' % (ch, v)]
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._writes = []
        self._lock = threading.Lock()
        self._ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()
        # Starting pymodbus takes seconds on a loaded machine: a generous wait, not a judgement.
        if not self._ready.wait(60):
            self.proc.kill()  # else reading its stderr would wait for it forever
            _, err = self.proc.communicate()
            raise RuntimeError('modbus peer did not start within 60 s: ' + err)
        if tcp_port:  # listening once it accepts a connection
            end = time.monotonic() + 10
            while True:
                try:
                    socket.create_connection(('127.0.0.1', tcp_port), 0.2).close()
                    break
                except OSError:
                    if time.monotonic() > end:
                        raise
                    time.sleep(0.02)
        else:
            time.sleep(0.3)

    def _read(self):
        for line in self.proc.stdout:
            d = json.loads(line)
            if d.get('ready'):
                self._ready.set()
                continue
            with self._lock:
                self._writes.append(d)

    def writes(self, fc=None):
        with self._lock:
            return [w for w in self._writes if fc is None or w['fc'] == fc]

    def wait_write(self, predicate, timeout=5.0, start=0):
        """The first write (index >= start) for which predicate holds, or None."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                ws = list(self._writes[start:])
            for w in ws:
                if predicate(w):
                    return w
            time.sleep(0.005)
        return None

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)


def outputs(w):
    """The analog output volts of an FC16 write (1 mV counts)."""
    return [signed(v) / 1000.0 for v in w['values']]


class SerialLink:
    """Two pseudo-terminals joined back to back (what a USB-RS485 pair of cables would be):
    the peer opens one end's path, the process under test the other's."""

    def __init__(self):
        self.m1, s1 = pty.openpty()
        self.m2, s2 = pty.openpty()
        for fd in (s1, s2):
            tty.setraw(fd)
        self.a, self.b = os.ttyname(s1), os.ttyname(s2)
        self._slaves = (s1, s2)
        self._stop = False
        threading.Thread(target=self._relay, daemon=True).start()

    def _relay(self):
        import select
        while not self._stop:
            r, _, _ = select.select([self.m1, self.m2], [], [], 0.05)
            for fd in r:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                os.write(self.m2 if fd == self.m1 else self.m1, data)

    def close(self):
        self._stop = True
        time.sleep(0.1)
        for fd in (self.m1, self.m2) + self._slaves:
            os.close(fd)
