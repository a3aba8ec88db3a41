"""What the operator's scripts share: finding the build, reading an evaluated
configuration through auv-config (never a parser of our own), and parsing the
value syntax auv-config prints."""
import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def build_dir():
    return pathlib.Path(os.environ.get('AUV_BUILD', ROOT / 'build'))


# The generated LCM types (import auv) live in the build.
if str(build_dir() / 'gen' / 'python') not in sys.path:
    sys.path.insert(0, str(build_dir() / 'gen' / 'python'))


def bin_path(name):
    return str(build_dir() / 'bin' / ('auv-' + name))


DEFAULT_LCM_URL = 'udpm://239.255.76.67:7667?ttl=0'


def with_receive_buffer(url, size=8 << 20):
    """url asking for a kernel receive buffer of size bytes (udpm only; a url that already
    names one keeps its own): what lib/proc asks for every process, 8 MB by default."""
    if url.startswith('udpm://') and 'recv_buf_size=' not in url:
        url += ('&' if '?' in url else '?') + 'recv_buf_size=%d' % size
    return url


def frames_url(url, env=None):
    """The camera frames' LCM group for the bus url (docs/running.md, The frames' group), as
    lib/proc's auv_proc_frames_url says it: $AUV_FRAMES_URL if set, else for udpm the same
    multicast group on the next port (a port of its own: Linux hands a socket every group
    joined on its port, so another group on the same port would not keep frames away), else
    url itself (a log file carries every channel)."""
    env = os.environ if env is None else env
    if env.get('AUV_FRAMES_URL'):
        return env['AUV_FRAMES_URL']
    m = re.match(r'udpm://([^:?]*)(?::(\d+))?(\?.*)?$', url)
    if not m:
        return url
    port = int(m.group(2) or 7667)
    port = port if 0 < port < 65535 else 7667
    return 'udpm://%s:%d%s' % (m.group(1) or '239.255.76.67', port + 1, m.group(3) or '')


def bus_urls(cli_url, cfg, env=None):
    """(the bus, the frames' group) for a program given --lcm-url cli_url (or None) and the
    evaluated configuration cfg: the bus is cli_url, $LCM_DEFAULT_URL, lcm.url or LCM's
    default; the frames' group is $AUV_FRAMES_URL, lcm.frames_url when the bus is the
    configured one, else the bus's own (frames_url): a bus given on the command line or in
    the environment takes its frames along."""
    env = os.environ if env is None else env
    url = cli_url or env.get('LCM_DEFAULT_URL') or cfg.get('lcm.url') or DEFAULT_LCM_URL
    configured_bus = not cli_url and not env.get('LCM_DEFAULT_URL')
    frames = env.get('AUV_FRAMES_URL') or (configured_bus and cfg.get('lcm.frames_url')) or frames_url(url, env)
    return url, frames


def logger_env(env):
    """The environment to start lcm-logger in: with auv-logger-queue.so preloaded
    (procs/logwriter/logger_queue), which deepens its subscription's queue beyond
    liblcm's 30 messages, past which liblcm drops what arrives. None when the build
    has no such file."""
    queue = build_dir() / 'lib' / 'auv-logger-queue.so'
    if not queue.exists():
        return None
    out = dict(env)
    out['LD_PRELOAD'] = ' '.join(x for x in (env.get('LD_PRELOAD', ''), str(queue)) if x)
    return out


def priority_setter(nice=0, realtime=0, who='auv-run'):
    """A preexec_fn for subprocess.Popen that gives the child its priority before exec, or
    None when it needs none: nice lowers it (1..19); realtime puts it in SCHED_FIFO at that
    priority when the caller may (root or CAP_SYS_NICE), else the child runs as usual and
    says so on its stdout. The supervisor starts its components with it, and so do the
    tests that start the same processes themselves (docs/config/supervisor.md)."""
    if not nice and not realtime:
        return None

    def set_priority():
        if nice:
            os.nice(nice)
        if realtime:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(realtime))
            except OSError as e:
                os.write(1, b'%s: realtime priority %d refused (%s): running as usual\n' % (
                    who.encode(), realtime, e.strerror.encode()))
    return set_priority


def last_error(path, n=2):
    """The last lines of a component's output that say what went wrong (its error lines,
    else its last lines), for the supervisor to print when the component fails to start."""
    try:
        lines = [l.rstrip() for l in open(path, errors='replace') if l.strip()]
    except OSError:
        return []
    said = [l for l in lines if ' error' in l or 'error:' in l or l.startswith('config')]
    return (said or lines)[-n:]


class ConfigError(Exception):
    pass


_TOKEN = re.compile(r'\s*(?:(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|-?inf)|(?P<str>"(?:[^"\\]|\\.)*")'
                    r'|(?P<null>null)|(?P<open>[\[{])|(?P<close>[\]}])|(?P<comma>,))')


def parse_value(text):
    """One value as auv-config prints it: 5, "on", [0, 0.25, 0], {2, 3, 0, 1}, null.
    Vectors come back as tuples of 3 floats, lists as Python lists."""
    pos = 0

    def value():
        nonlocal pos
        m = _TOKEN.match(text, pos)
        if not m:
            raise ConfigError('cannot read value %r at %d' % (text, pos))
        pos = m.end()
        if m.group('num') is not None:
            return float(m.group('num'))
        if m.group('str') is not None:
            s = m.group('str')[1:-1]
            return re.sub(r'\\(.)', lambda e: {'n': '\n', 't': '\t'}.get(e.group(1), e.group(1)), s)
        if m.group('null') is not None:
            return None
        if m.group('open') is not None:
            close = ']' if m.group('open') == '[' else '}'
            items = []
            while True:
                m2 = _TOKEN.match(text, pos)
                if m2 and m2.group('close') == close:
                    pos = m2.end()
                    break
                items.append(value())
                m2 = _TOKEN.match(text, pos)
                if m2 and m2.group('comma'):
                    pos = m2.end()
            return tuple(items) if close == ']' else items
        raise ConfigError('unexpected %r in %r' % (m.group(0), text))

    v = value()
    if text[pos:].strip():
        raise ConfigError('trailing text in value %r' % text)
    return v


def load_config(path, overrides=()):
    """Evaluates a configuration with auv-config and returns {"section.key": value}.
    Raises ConfigError with auv-config's own diagnostics."""
    cmd = [bin_path('config'), str(path), '--dump']
    for o in overrides:
        cmd += ['--set', o]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise ConfigError(p.stderr.strip() or p.stdout.strip() or 'auv-config failed (%d)' % p.returncode)
    cfg = {}
    for line in p.stdout.splitlines():
        if not line.strip() or line.lstrip().startswith('#'):
            continue
        key, sep, val = line.partition(' = ')
        if not sep:
            raise ConfigError('unexpected line from auv-config: %r' % line)
        cfg[key.strip()] = parse_value(val.strip())
    return cfg, p.stdout


def truthy(v):
    if isinstance(v, str):
        return v.lower() in ('on', 'yes', 'true', '1')
    return bool(v)


# ---------------------------------------------------------------- LCM logs
def message_types():
    """{packed fingerprint (the first 8 bytes of a message): class} for every auv type."""
    import auv
    out = {}
    for name in dir(auv):
        cls = getattr(auv, name)
        if isinstance(cls, type) and hasattr(cls, '_get_packed_fingerprint'):
            out[cls._get_packed_fingerprint()] = cls
    return out


class UnknownType(Exception):
    """A message whose fingerprint is none of this build's types: it was made with other
    message definitions (a changed type, an unknown one), and is never decoded."""


def decode(data, types=None, channel='?'):
    """Decodes a message by its fingerprint; UnknownType names the channel and the fingerprint."""
    types = types if types is not None else message_types()
    cls = types.get(bytes(data[:8]))
    if cls is None:
        raise UnknownType('%s: fingerprint %s is not one of this build\'s message types (the log was made '
                          'with other message definitions)' % (channel, bytes(data[:8]).hex()))
    return cls.decode(data)


def message_fields(msg, prefix=''):
    """A decoded message as {field path: value}, nested structs and arrays flattened
    (state.position[0], ...), for comparing two field by field."""
    out = {}
    for f in msg.__slots__:
        v = getattr(msg, f)
        key = prefix + f
        if isinstance(v, map):  # lcm-gen's Python decodes boolean arrays lazily
            v = list(v)
        if hasattr(v, '__slots__'):
            out.update(message_fields(v, key + '.'))
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                if hasattr(x, '__slots__'):
                    out.update(message_fields(x, '%s[%d].' % (key, i)))
                else:
                    out['%s[%d]' % (key, i)] = x
            if not v:
                out[key + '[]'] = ()
        else:
            out[key] = v
    return out


def read_channels(path, types, who):
    """{channel: [decoded message, ...]} for the channels of types ({channel: class}) in an
    LCM log; an event of another type (fingerprint) or that does not decode is counted by
    channel and fingerprint and reported on stderr as `who: ...`, never fatal. Returns the
    messages and the number left out."""
    import lcm
    out = {ch: [] for ch in types}
    known = message_types()
    bad = {}
    for ev in lcm.EventLog(str(path), 'r'):
        t = types.get(ev.channel)
        if t is None:
            continue
        fp = bytes(ev.data[:8])
        try:
            if fp != t._get_packed_fingerprint():
                raise ValueError
            out[ev.channel].append(t.decode(ev.data))
        except Exception:
            other = known.get(fp)
            key = (ev.channel, fp.hex(), other.__name__ if other else 'unknown to this build')
            bad[key] = bad.get(key, 0) + 1
    for (ch, fp, what), n in sorted(bad.items()):
        print('%s: %s: %d message(s) of type %s (fingerprint %s), not %s: left out' % (
            who, ch, n, what, fp, types[ch].__name__), file=sys.stderr)
    return out, sum(bad.values())


def first_utime(path):
    """The utime of a log's first message of this project (every type starts with its int64
    utime after the 8-byte fingerprint): the run's start in mission time; None when none."""
    import lcm
    known = message_types()
    for ev in lcm.EventLog(str(path), 'r'):
        if len(ev.data) >= 16 and bytes(ev.data[:8]) in known:
            return int.from_bytes(ev.data[8:16], 'big', signed=True)
    return None
