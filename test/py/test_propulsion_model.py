"""The thrust-to-voltage model in config/vehicle.conf is the one auv-calibrate thruster gets from the
bench data it documents (docs/config/propulsion.md), and the process accepts it."""
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
CALIBRATE = ROOT / 'script' / 'auv-calibrate'


def config_value(bin_path, key):
    out = subprocess.run([bin_path('config'), str(ROOT / 'config' / 'vehicle.conf'), '--get', key],
                         capture_output=True, text=True, check=True).stdout.strip()
    return out.split('=', 1)[1].strip() if '=' in out else out


def reals(text):
    return [float(x) for x in text.strip('{} ').split(',')]


def test_configured_model_is_the_fit_of_the_bench_data(bin_path, tmp_path):
    out = subprocess.run([sys.executable, str(CALIBRATE), 'thruster', '--out', str(tmp_path),
                          '--max-forward', config_value(bin_path, 'propulsion.max_forward_thrust'),
                          '--max-reverse', config_value(bin_path, 'propulsion.max_reverse_thrust')],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    line = next(l for l in out.stdout.splitlines() if l.strip().startswith('thrust_model'))
    fitted = reals(line.split('=', 1)[1].rstrip(';'))
    configured = reals(config_value(bin_path, 'propulsion.thrust_model'))
    assert len(configured) == 4 and configured[0] == 0
    for f, c in zip(fitted, configured):
        assert abs(f - c) <= 1e-4 * abs(f) + 1e-12, (fitted, configured)
    assert 'increasing over the range' in out.stdout


def test_fit_refuses_a_range_where_the_model_turns_back(bin_path, tmp_path):
    # Far beyond the data the cubic turns back: the fit says so and fails.
    out = subprocess.run([sys.executable, str(CALIBRATE), 'thruster', '--out', str(tmp_path), '--max-forward', '2000',
                          '--max-reverse', '-2000'], capture_output=True, text=True)
    assert out.returncode == 1 and 'NOT increasing' in out.stdout
