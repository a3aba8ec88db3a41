"""auv-config: the evaluated configuration on the command line."""
import subprocess

from conftest import BUILD, ROOT


def config(*args):
    return subprocess.run([str(BUILD / 'bin' / 'auv-config'), *args], capture_output=True, text=True, timeout=30,
                          cwd=ROOT)


def test_example_values():
    p = config('config/example.conf', '--get', 'depth.b', '--get', 'downcam.brightness', '--get',
               'propulsion.channels', '--get', 'dvl.offset_from_center', '--get', 'devices.downcam')
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == ['5', '0.5', '{2, 3, 0, 1}', '[0, 0.25, 0]', '"off"']


def test_dump_lists_every_key_in_order():
    p = config('config/example.conf')
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith('# The evaluated configuration, from: config/example.conf')
    assert lines[1] == 'devices.dmm32 = "on"'
    assert 'propulsion.max_forward_thrust = 44.482216152605' in lines
    assert 'propulsion.max_reverse_thrust = -17.792886461042' in lines
    assert lines[-1] == 'robot.no_log = 0'
    assert len(lines) == 41
    assert config('config/example.conf', '--dump').stdout == p.stdout


def test_overrides():
    p = config('config/example.conf', '--set', 'depth.a=0.25', '--set', 'robot.no_log = depth.a * 4', '--get',
               'depth.a', '--get', 'robot.no_log', '--get', 'depth.b')
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == ['0.25', '1', '5']


def test_sim_includes_vehicle():
    p = config('config/sim.conf', '--get', 'devices.sim', '--get', 'depth.b', '--get', 'devices.downcam')
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == ['"on"', '5', '"on"']
    assert config('config/vehicle.conf', '--get', 'devices.downcam').stdout == '"off"\n'


def test_errors_and_exit_codes(tmp_path):
    bad = tmp_path / 'bad.conf'
    bad.write_text('a {\n  x = 1;\n  y = x + nope;\n  z = "a" - 1;\n}\n')
    p = config(str(bad))
    assert p.returncode == 65
    assert p.stderr.splitlines() == [
        "%s:3:11: error: undefined name 'nope' (not a key defined above in section 'a', nor a constant)" % bad,
        "%s:4:11: error: cannot apply '-' to a string and a real" % bad,
    ]
    assert p.stdout == ''
    p = config('config/example.conf', '--get', 'depth.nothing')
    assert p.returncode == 1 and 'depth.nothing is not in config/example.conf' in p.stderr
    p = config('config/example.conf', '--set', 'depth.a = oops')
    assert p.returncode == 65 and "--set:1:11: error: undefined name 'oops'" in p.stderr
    assert config(str(tmp_path / 'none.conf')).returncode == 65
    assert config().returncode == 64


def test_exact_reads_back_the_same_configuration(tmp_path):
    """--exact: a configuration of literals that evaluates to the same doubles, where the
    dump rounds them to 15 digits for reading (what a replay starts a process on)."""
    src = tmp_path / 'a.conf'
    src.write_text('s {\n  x = 0.5 / (0.5 - 0.4);\n  v = [0.1 + 0.2, 1, -0];\n  l = {1 / 3, "a\\"b"};\n}\n'
                   't { y = s.x * 2; }\n')
    dump = config(str(src), '--get', 's.x').stdout.strip()
    assert dump == '5'
    exact = config(str(src), '--exact')
    assert exact.returncode == 0, exact.stderr
    assert '  x = 5.000000000000001;' in exact.stdout and '0.30000000000000004' in exact.stdout
    again = tmp_path / 'b.conf'
    again.write_text(exact.stdout)
    second = config(str(again), '--exact')
    assert second.stdout.split('\n', 1)[1] == exact.stdout.split('\n', 1)[1]
    assert config(str(again), '--dump').stdout.split('\n', 1)[1] == config(str(src), '--dump').stdout.split('\n', 1)[1]
