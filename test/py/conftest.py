"""Fixtures every Python test shares.

- lcm_url: a private LCM URL per test (its own multicast port, ttl=0), so tests never hear each other.
- bin_path(name): the path of build/bin/auv-<name> in the build being tested ($AUV_BUILD).
- run_dir: a fresh run directory, also set as AUV_RUN_DIR for processes the test starts.
- proc_env: an environment for child processes (AUV_RUN_DIR, LCM_DEFAULT_URL set to lcm_url).
"""
import itertools
import os
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUILD = pathlib.Path(os.environ.get('AUV_BUILD', ROOT / 'build'))
# The operator's scripts' module (auvtools) and the generated types (auv), for a test file
# run on its own as much as for the whole suite.
for _path in (ROOT / 'script' / 'lib', BUILD / 'gen' / 'python'):
    if str(_path) not in sys.path:
        sys.path.append(str(_path))

# Ports below the kernel's ephemeral range (32768 up: a socket bound there by anyone, an
# outgoing connection's say, takes the port from a test's multicast group), and apart from
# other project defaults. Every other port: a test's camera frames take the next one (their
# group, auvtools.frames_url). The pid keeps parallel runs apart: a whole suite takes about
# 300 buses, each run gets a block of 600 ports of its own, so two suites at once (two users'
# on one machine, whose LCM sockets cannot share a port) rarely meet.
_ports = itertools.count(11000 + (os.getpid() % 35) * 600, 2)


@pytest.fixture
def lcm_url():
    return 'udpm://239.255.76.67:%d?ttl=0' % next(_ports)


@pytest.fixture
def bin_path():
    def find(name):
        p = BUILD / 'bin' / ('auv-' + name)
        if not p.exists():
            pytest.fail('%s is not built (make)' % p)
        return str(p)
    return find


@pytest.fixture
def run_dir(tmp_path):
    d = tmp_path / 'run'
    d.mkdir()
    return d


@pytest.fixture
def proc_env(run_dir, lcm_url):
    env = dict(os.environ)
    env['AUV_RUN_DIR'] = str(run_dir)
    env['LCM_DEFAULT_URL'] = lcm_url
    return env
