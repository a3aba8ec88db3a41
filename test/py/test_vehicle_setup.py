"""The vehicle's set-up files (docs/vehicle.md): the udev rules give exactly the device names
config/vehicle.conf uses, and are well formed; the systemd unit passes systemd-analyze verify
and starts the supervisor with the vehicle's configuration.

The rules are read by a grammar of udev(7)'s keys and operators here: Debian 12's udevadm
(systemd 252) has no `udevadm verify` (systemd 253), and `udevadm test` needs the device itself
in sysfs."""
import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

import auvtools

ROOT = pathlib.Path(__file__).resolve().parents[2]
RULES = ROOT / 'config' / 'udev' / '99-auv.rules'
UNIT = ROOT / 'config' / 'systemd' / 'auv.service'

# udev(7): the keys a rule may match or assign, with the operators each takes.
MATCH_KEYS = {'ACTION', 'DEVPATH', 'KERNEL', 'KERNELS', 'NAME', 'SUBSYSTEM', 'SUBSYSTEMS', 'DRIVER', 'DRIVERS',
              'ATTR', 'ATTRS', 'ENV', 'TAG', 'TAGS', 'PROGRAM', 'RESULT', 'TEST', 'SYSCTL', 'CONST'}
ASSIGN_KEYS = {'SYMLINK', 'OWNER', 'GROUP', 'MODE', 'ENV', 'TAG', 'RUN', 'LABEL', 'GOTO', 'IMPORT', 'OPTIONS',
               'NAME', 'ATTR', 'SYSCTL', 'SECLABEL'}
PAIR = re.compile(r'\s*(?P<key>[A-Z_]+)(?:\{(?P<attr>[^}]+)\})?\s*(?P<op>==|!=|\+=|-=|:=|=)\s*"(?P<value>[^"]*)"\s*(,|$)')


def parse_rule(line, where):
    """One rule line as a list of (key, attr, op, value); what udev would not read fails."""
    pos, pairs = 0, []
    while pos < len(line):
        m = PAIR.match(line, pos)
        assert m, '%s: cannot read a key from %r' % (where, line[pos:])
        key, op = m.group('key'), m.group('op')
        if op in ('==', '!='):
            assert key in MATCH_KEYS, '%s: %s is not a match key' % (where, key)
        else:
            assert key in ASSIGN_KEYS, '%s: %s is not an assignment key' % (where, key)
        pairs.append((key, m.group('attr'), op, m.group('value')))
        pos = m.end()
    assert any(op == '==' for _, _, op, _ in pairs), '%s: a rule that matches everything' % where
    return pairs


def rules():
    return [parse_rule(line, '%s:%d' % (RULES, n)) for n, line in enumerate(RULES.read_text().splitlines(), 1)
            if line.strip() and not line.lstrip().startswith('#')]


def test_udev_rules_give_the_names_the_vehicle_configuration_uses():
    made = sorted('/dev/' + v for r in rules() for k, _, op, v in r if k == 'SYMLINK')
    assert len(made) == len(set(made)), made
    cfg, _ = auvtools.load_config(ROOT / 'config' / 'vehicle.conf')
    used = sorted(v for k, v in cfg.items() if k.endswith('.device') and isinstance(v, str) and v.startswith('/dev/'))
    # the RS-485 adapter is the DAC module's other way in, named in the dac section's comment
    assert made == sorted(used + ['/dev/auv/rs485']), (made, used)
    assert 'rtu:/dev/auv/rs485:' in (ROOT / 'config' / 'vehicle.conf').read_text()
    for r in rules():
        # every serial adapter and camera is told apart by something of its own
        assert any(k in ('ATTRS', 'ENV') and attr in ('serial', 'ID_PATH') for k, attr, _, _ in r), r


def test_udev_rule_reader_refuses_what_udev_would():
    # the check above can fail: a misspelt key, a missing quote, a rule matching nothing
    for bad in ('SUBSYSTEM=="tty", ATTRS{serial}=="X", SYMLNK+="auv/dvl"',
                'SUBSYSTEM=="tty", ATTRS{serial}==X, SYMLINK+="auv/dvl"',
                'SYMLINK+="auv/dvl"'):
        with pytest.raises(AssertionError):
            parse_rule(bad, 'bad')


def verify(unit_text, tmp_path):
    analyze = shutil.which('systemd-analyze')
    if not analyze:
        pytest.fail('systemd-analyze is missing: make deps installs it (Debian package systemd)')
    unit = tmp_path / 'auv.service'
    # the unit names the checkout at /opt/auv: verify it against this one
    unit.write_text(unit_text.replace('/opt/auv', str(ROOT)))
    return subprocess.run([analyze, 'verify', str(unit)], capture_output=True, text=True)


def test_systemd_unit_verifies(tmp_path):
    (ROOT / '.venv' / 'bin' / 'python').exists() or pytest.fail('.venv is missing: make deps')
    p = verify(UNIT.read_text(), tmp_path)
    assert p.returncode == 0 and not p.stderr.strip() and not p.stdout.strip(), p.stdout + p.stderr
    text = UNIT.read_text()
    exec_start = [l for l in text.splitlines() if l.startswith('ExecStart=')]
    assert len(exec_start) == 1
    assert 'script/auv-run --config /opt/auv/config/vehicle.conf' in exec_start[0]
    for line in ('Restart=on-failure', 'User=auv', 'AmbientCapabilities=CAP_SYS_NICE',
                 'CapabilityBoundingSet=CAP_SYS_NICE', 'StandardOutput=journal', 'WantedBy=multi-user.target'):
        assert line in text.splitlines(), line


def test_systemd_verify_finds_a_broken_unit(tmp_path):
    broken = UNIT.read_text().replace('Restart=on-failure', 'Restart=sometimes')
    p = verify(broken, tmp_path)
    assert 'restart specifier' in p.stderr and 'sometimes' in p.stderr, p.stderr


def make_run(*args):
    """`make run ...` with PYTHON=echo: the supervisor's command line as the Makefile gives it,
    for the build under test (SAN=1 for build/san), run from the checkout."""
    san = ['SAN=1'] if pathlib.Path(os.environ.get('AUV_BUILD', 'build')).name == 'san' else []
    p = subprocess.run(['make', '-s', '--no-print-directory', 'run', 'PYTHON=echo'] + san + list(args), cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    return p.stdout.strip().splitlines()[-1]


def test_make_run_passes_the_vehicle_configuration_and_mission_in_real_time():
    mission = 'script/missions/calibrate-dvl.auv'
    assert make_run('CONFIG=config/vehicle.conf', 'MISSION=' + mission) == \
        'script/auv-run --config config/vehicle.conf --mission %s --warp 1' % mission
    # the simulator keeps its warp; a warp asked for is passed on (and refused below)
    assert make_run('MISSION=' + mission).endswith('--config config/sim.conf --mission %s --warp 4' % mission)
    assert make_run('CONFIG=config/vehicle.conf', 'MISSION=m.auv', 'WARP=3').endswith('--mission m.auv --warp 3')


def test_auv_run_refuses_a_warp_with_real_devices(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / 'script' / 'auv-run'), '--config', str(ROOT / 'config' / 'vehicle.conf'),
                        '--mission', str(ROOT / 'script' / 'missions' / 'demo.auv'), '--warp', '4',
                        '--logs', str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 64, p.stdout + p.stderr
    assert 'auv-run: --warp 4 with real devices (devices.sim is off in %s)' % (ROOT / 'config' / 'vehicle.conf') in p.stderr
    assert not list(tmp_path.iterdir())  # nothing started, no run made
