"""The examples of docs/language.md run as the reference shows them.

Every ```auv block of the page that holds an expectation comment (the language suite's
`# expect:` forms, see test_script_suite.py) is a whole program: it is written to a file,
run by auv-script and checked like a file of test/script/. The configuration example is
evaluated by auv-config and must print the listing the page shows.
"""
import re
import subprocess

import pytest

from conftest import BUILD, ROOT
from test_script_suite import EXPECT, check_script

PAGE = ROOT / 'docs' / 'language.md'
BLOCK = re.compile(r'^```(\w*)\n(.*?)^```$', re.M | re.S)


def blocks(kind):
    """The page's fenced blocks with this info string: (text, line of the block's first line)."""
    page = PAGE.read_text()
    return [(m.group(2), page.count('\n', 0, m.start()) + 2) for m in BLOCK.finditer(page) if m.group(1) == kind]


EXAMPLES = [(text, line) for text, line in blocks('auv') if any(EXPECT.search(l) for l in text.splitlines())]


def test_the_page_has_examples():
    assert len(EXAMPLES) >= 12, len(EXAMPLES)


@pytest.mark.parametrize('text,line', EXAMPLES, ids=['line%d' % line for _, line in EXAMPLES])
def test_example(tmp_path, text, line):
    path = tmp_path / ('language_md_line%d.auv' % line)
    path.write_text(text)
    check_script(path)


def test_configuration_example(tmp_path):
    """The session under "Configuration files": the files it cats, and the listing it shows."""
    page = PAGE.read_text()
    session = next(t for t, _ in blocks('') if '$ build/bin/auv-config top.conf' in t)
    parts = re.split(r'^\$ (.*)\n', session, flags=re.M)
    commands = dict(zip(parts[1::2], parts[2::2]))
    for name in ('base.conf', 'top.conf'):
        (tmp_path / name).write_text(commands['cat ' + name])
    p = subprocess.run([str(BUILD / 'bin' / 'auv-config'), 'top.conf'], cwd=tmp_path, capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout == commands['build/bin/auv-config top.conf'], p.stdout
    assert page.count('$ build/bin/auv-config top.conf') == 1
