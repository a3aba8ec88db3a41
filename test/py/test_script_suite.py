"""The language suite: every test/script/**/*.auv run by auv-script, checked
against the expectations written in it as comments.

  # expect: TEXT                 the next line the script prints is TEXT
  # expect error: MESSAGE        a compile error on this line, its message starting
                                 with MESSAGE; every compile error must be expected
  # expect runtime error: MSG    the run stops on this line with this message
  # expect stack: NAME           the runtime error's call stack has "  at NAME (FILE:LINE)"
  # args: --budget 1000          options for auv-script

A file with no expectation of an error must exit 0; with compile errors, 65;
with a runtime error, 70. Each expectation counts as one case.
"""
import pathlib
import re
import subprocess

import pytest

from conftest import BUILD, ROOT

SUITE = ROOT / 'test' / 'script'
FILES = sorted(p for p in SUITE.rglob('*.auv') if p.name != 'seed_waypoint.auv')

EXPECT = re.compile(r'#\s*expect( error| runtime error| stack)?:\s?(.*)$')
ARGS = re.compile(r'#\s*args:\s*(.*)$')
COMPILE_ERR = re.compile(r'^(.*):(\d+):(\d+): error: (.*)$')
RUNTIME_ERR = re.compile(r'^(.*):(\d+): runtime error: (.*)$')


def expectations(path):
    out, errors, runtime, stack, args = [], [], None, [], []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        m = EXPECT.search(line)
        if m:
            kind, text = m.group(1), m.group(2).rstrip()
            if kind is None:
                out.append(m.group(2))
            elif kind == ' error':
                errors.append((n, text))
            elif kind == ' runtime error':
                runtime = (n, text)
            else:
                stack.append(text)
        m = ARGS.search(line)
        if m:
            args += m.group(1).split()
    return out, errors, runtime, stack, args


def run(path, args=(), timeout=120):
    return subprocess.run([str(BUILD / 'bin' / 'auv-script'), *args, str(path)], capture_output=True, text=True,
                          timeout=timeout)


def check_script(path):
    """Runs one script and asserts what its expectation comments say."""
    out, errors, runtime, stack, args = expectations(path)
    p = run(path, args)
    if errors:
        assert p.returncode == 65, p.stderr
        got = []
        for line in p.stderr.splitlines():
            m = COMPILE_ERR.match(line)
            assert m, 'not a compile error line: %r' % line
            assert m.group(1) == str(path)
            got.append((int(m.group(2)), m.group(4)))
        for want in errors:
            assert any(g[0] == want[0] and g[1].startswith(want[1]) for g in got), \
                'expected at line %d: %r\ngot:\n%s' % (want[0], want[1], p.stderr)
        assert len(got) == len(errors), 'unexpected errors:\n' + p.stderr
        return
    lines = p.stdout.splitlines()
    assert lines == out, 'stdout differs\nstderr:\n' + p.stderr
    if runtime:
        assert p.returncode == 70, p.stderr
        first = p.stderr.splitlines()[0]
        m = RUNTIME_ERR.match(first)
        assert m, first
        assert m.group(1) == str(path) and int(m.group(2)) == runtime[0], first
        assert m.group(3).startswith(runtime[1]), first
        for name in stack:
            assert re.search(r'^  at %s \(%s:\d+\)$' % (re.escape(name), re.escape(str(path))), p.stderr, re.M), p.stderr
    else:
        assert p.returncode == 0, p.stderr
        assert p.stderr == ''


@pytest.mark.parametrize('path', FILES, ids=[str(p.relative_to(SUITE)) for p in FILES])
def test_script(path):
    check_script(path)


def test_suite_is_large():
    """The suite covers the language with hundreds of cases."""
    cases = 0
    for path in FILES:
        out, errors, runtime, stack, _ = expectations(path)
        cases += len(out) + len(errors) + (1 if runtime else 0) + len(stack)
    assert cases >= 300, cases


def test_seed_waypoint_diagnostic():
    """The original example: its constructors are named Test, so new Waypoint(3 args) has none."""
    path = SUITE / 'seed_waypoint.auv'
    p = run(path)
    assert p.returncode == 65
    lines = p.stderr.splitlines()
    assert len(lines) == 1, p.stderr
    m = COMPILE_ERR.match(lines[0])
    assert m and int(m.group(2)) == 53, lines[0]
    assert 'no constructor of Waypoint takes 3 arguments' in m.group(4)
    assert "'Test' look like constructors" in m.group(4)


def test_corrected_waypoint_mission_runs():
    p = run(ROOT / 'script' / 'missions' / 'waypoint.auv')
    assert p.returncode == 0, p.stderr
    assert p.stdout == '[stand-in] queueBehavior(Waypoint[[0, 2, -1],3.141592653589793])\n'


def test_disassemble_lists_code():
    p = run(ROOT / 'script' / 'missions' / 'waypoint.auv', ['--disassemble'])
    assert p.returncode == 0, p.stderr
    assert 'function Waypoint.onThink' in p.stdout
    assert 'CALLM' in p.stdout and 'RET0' in p.stdout


def test_runaway_loop_ends_with_budget_error(tmp_path):
    f = tmp_path / 'spin.auv'
    f.write_text('main() {\n  while (1) { }\n}\n')
    p = run(f, ['--budget', '100000'])
    assert p.returncode == 70
    assert p.stderr.startswith('%s:2: runtime error: instruction budget exceeded' % f)
    assert '  at main (%s:2)' % f in p.stderr


def test_default_budget_is_finite(tmp_path):
    f = tmp_path / 'spin.auv'
    f.write_text('main() { i = 0; while (1) { i = i + 1; } }\n')
    p = run(f, timeout=600)  # about a second; much longer under the sanitizers
    assert p.returncode == 70 and 'instruction budget exceeded' in p.stderr


def test_memory_cap(tmp_path):
    f = tmp_path / 'hog.auv'
    f.write_text('main() {\n  l = {};\n  while (1) { l.add("x" + l.size()); }\n}\n')
    p = run(f, ['--memory', '8', '--budget', '1000000000'])
    assert p.returncode == 70
    assert 'out of memory' in p.stderr.splitlines()[0]


def test_exit_codes_for_usage_and_missing_file(tmp_path):
    assert run(tmp_path / 'none.auv').returncode == 66
    assert subprocess.run([str(BUILD / 'bin' / 'auv-script')], capture_output=True).returncode == 64


def test_deep_nesting_is_an_error_not_a_crash(tmp_path):
    cases = {
        'parens': 'main() { x = ' + '(' * 100000 + '1' + ')' * 100000 + '; }\n',
        'chain': 'main() { x = 1' + ' + 1' * 100000 + '; }\n',
        'ifs': 'main() { ' + 'if (1) ' * 100000 + 'x = 1; }\n',
        'unary': 'main() { x = ' + '-' * 100000 + '1; }\n',
        'lists': 'main() { x = ' + '{' * 100000 + '}' * 100000 + '; }\n',
    }
    for name, text in cases.items():
        f = tmp_path / (name + '.auv')
        f.write_text(text)
        p = run(f)
        assert p.returncode == 65, (name, p.returncode, p.stderr[:300])
        assert 'nested too deeply (more than 200 levels)' in p.stderr, name


def test_nesting_within_the_limit_compiles(tmp_path):
    f = tmp_path / 'ok.auv'
    f.write_text('main() { x = ' + '(' * 150 + '1' + ')' * 150 + ' + 1' * 40 + '; print(x, "\\n"); }\n')
    p = run(f)
    assert p.returncode == 0, p.stderr
    assert p.stdout == '41\n'
