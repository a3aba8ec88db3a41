"""Starting auv-sim for a test and finding its devices (docs/simulator.md)."""
import os
import pathlib
import re
import subprocess
import time
from runkit import stop_process

ROOT = pathlib.Path(__file__).resolve().parents[2]
# The configuration the tests run the simulator on (AUV_SIM_CONF overrides it).
SIM_CONF = pathlib.Path(os.environ.get('AUV_SIM_CONF', ROOT / 'config' / 'sim.conf'))

_ENTRY = re.compile(r'^\s*(\w+)\s*=\s*"([^"]*)"\s*;')
_SECTION = re.compile(r'^\s*(\w+)\s*\{')


def read_devices(path):
    """sim-devices.conf as {'dvl.device': '/RUN/dev/dvl', 'dac.device': 'tcp://127.0.0.1:PORT', ...}."""
    out, section = {}, None
    for line in pathlib.Path(path).read_text().splitlines():
        m = _SECTION.match(line)
        if m:
            section = m.group(1)
            continue
        m = _ENTRY.match(line)
        if m and section:
            out['%s.%s' % (section, m.group(1))] = m.group(2)
    return out


def sim_priority(config, sets):
    """The simulator's priority as the supervisor would give it (realtime.sim), or None when
    the configuration does not evaluate (a test of a bad one)."""
    import auvtools  # on the path from conftest
    try:
        cfg, _ = auvtools.load_config(config, sets)
    except auvtools.ConfigError:
        return None
    return auvtools.priority_setter(realtime=int(cfg.get('realtime.sim', 0)), who='test')


class Sim:
    """auv-sim as a child process, stopped with SIGTERM by stop() (or on exit of a with block)."""

    def __init__(self, binary, run_dir, env, sets=(), config=SIM_CONF, warp=None, args=()):
        self.run_dir = pathlib.Path(run_dir)
        env = dict(env)
        if warp is not None:
            env['AUV_WARP'] = str(warp)
        argv = [binary, '--config', str(config)]
        for s in sets:
            argv += ['--set', s]
        argv += list(args)
        self.out = open(self.run_dir / 'sim.out', 'ab')
        self.proc = subprocess.Popen(argv, env=env, stdout=self.out, stderr=subprocess.STDOUT,
                                     preexec_fn=sim_priority(config, sets))
        ready = self.run_dir / 'sim-devices.conf'
        deadline = time.monotonic() + 15
        # This process's file: a killed predecessor in the same run directory may have left one.
        mine = '(pid %d)' % self.proc.pid
        while not (ready.exists() and mine in ready.read_text()):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError('auv-sim did not start: %s' % self.log())
            time.sleep(0.02)
        self.devices = read_devices(ready)

    def log(self):
        self.out.flush()
        return (self.run_dir / 'sim.out').read_text(errors='replace')

    def modbus_port(self):
        return int(self.devices['dac.device'].rsplit(':', 1)[1])

    def stop(self):
        code = stop_process(self.proc)
        self.out.close()
        return code

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def write_run_conf(run_dir, config=SIM_CONF):
    """run_dir/run.conf: config, then the simulator's sim-devices.conf, included as the
    supervisor includes them, so a process started on it opens the simulated devices."""
    run_dir = pathlib.Path(run_dir)
    run_conf = run_dir / 'run.conf'
    run_conf.write_text('include "%s";\ninclude "%s";\n' % (config, run_dir / 'sim-devices.conf'))
    return run_conf


def run_on_sim_devices(bin_path, name, run_dir, env, lcm_url, channel, msg_type, seconds):
    """Runs the device process `name` (auv-dvl: 'dvl') on a running simulator's devices
    (write_run_conf) for seconds, then terminates it: every `channel` message (decoded as
    msg_type) heard meanwhile. Its output is in run_dir/<name>.out."""
    import lcm
    run_dir = pathlib.Path(run_dir)
    run_conf = write_run_conf(run_dir)
    lc = lcm.LCM(lcm_url)
    msgs = []
    lc.subscribe(channel, lambda c, d: msgs.append(msg_type.decode(d)))
    out = open(run_dir / ('%s.out' % name), 'wb')
    proc = subprocess.Popen([bin_path(name), '--config', str(run_conf)], env=env, stdout=out,
                            stderr=subprocess.STDOUT)
    try:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            lc.handle_timeout(50)
    finally:
        proc.terminate()
        proc.wait(5)
        out.close()
    return msgs


def open_raw(path):
    """Opens a pseudo-terminal's slave side raw and non-blocking, as a device process would."""
    import termios
    import tty
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd, termios.TCSANOW)
    return fd


def read_for(fd, seconds):
    """Every byte that arrives on fd within seconds."""
    import select
    data = bytearray()
    end = time.monotonic() + seconds
    while True:
        left = end - time.monotonic()
        if left <= 0:
            return bytes(data)
        r, _, _ = select.select([fd], [], [], left)
        if r:
            try:
                data += os.read(fd, 65536)
            except BlockingIOError:
                pass


class Truth:
    """Every SIM_TRUTH message, collected by a thread (lcm handles in that thread only)."""

    def __init__(self, url):
        import threading

        import lcm
        from auv import sim_truth_t
        self._type = sim_truth_t
        from bus import listening
        self.lc = lcm.LCM(listening(url))
        self.msgs = []
        self._lock = threading.Lock()
        self._sub = self.lc.subscribe('SIM_TRUTH', self._on)
        self._sub.set_queue_capacity(10000)  # a simulator catching up sends a burst
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _on(self, channel, data):
        m = self._type.decode(data)
        with self._lock:
            self.msgs.append(m)

    def _run(self):
        while not self._stop:
            self.lc.handle_timeout(50)

    def all(self):
        with self._lock:
            return list(self.msgs)

    def latest(self):
        with self._lock:
            return self.msgs[-1] if self.msgs else None

    def wait(self, predicate, timeout):
        """The first message (from now on) for which predicate holds, or None."""
        end = time.monotonic() + timeout
        seen = 0
        while time.monotonic() < end:
            msgs = self.all()
            for m in msgs[seen:]:
                if predicate(m):
                    return m
            seen = len(msgs)
            time.sleep(0.01)
        return None

    def nearest(self, utime):
        msgs = self.all()
        return min(msgs, key=lambda m: abs(m.utime - utime)) if msgs else None

    def close(self):
        self._stop = True
        self._thread.join(1)
        self.lc.unsubscribe(self._sub)


def load_config(overrides=(), config=SIM_CONF):
    import auvtools  # on the path from conftest
    cfg, _ = auvtools.load_config(config, overrides)
    return cfg


def output_registers(cfg, wrench):
    """The analog output registers (1 mV counts, docs/protocols/dac.md) that make the
    vehicle's thrusters produce `wrench` (surge, sway, heave N; yaw N m), computed here
    from the configured geometry and cubic model with numpy, independently of lib/thruster."""
    import numpy as np
    pos = np.array(cfg['propulsion.thruster_positions'], float)
    dirs = np.array(cfg['propulsion.thruster_directions'], float)
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    B = np.vstack([dirs[:, 0], dirs[:, 1], dirs[:, 2], pos[:, 0] * dirs[:, 1] - pos[:, 1] * dirs[:, 0]])
    force = np.linalg.lstsq(B, np.array(wrench, float), rcond=None)[0]
    c = cfg['propulsion.thrust_model']
    channels = [int(x) for x in cfg['propulsion.channels']]
    inverted = [bool(x) for x in cfg.get('propulsion.inversions', [0] * len(channels))]
    regs = [0] * 8
    for i, f in enumerate(force):
        v = c[0] + c[1] * f + c[2] * f * f + c[3] * f ** 3
        if inverted[i]:
            v = -v
        regs[channels[i]] = int(round(v * 1000)) & 0xffff
    return regs, force
