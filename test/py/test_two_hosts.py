"""Two computers on one machine: network namespaces joined by a veth pair, LCM at
ttl=1 between them. The cameras and their vision run on one 'host', everything else
on the other; the demo mission completes."""
import os
import subprocess
import sys
import threading
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def sh(*cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError('%s: %s' % (' '.join(cmd), p.stderr.strip()))


@pytest.fixture
def two_hosts():
    """auvt-ctl (control) and auvt-vis (vision), link-local addresses on a veth pair,
    multicast routed over it. Removed afterwards, whatever happened."""
    tag = str(os.getpid() % 10000)
    ctl, vis = 'auvt-ctl-' + tag, 'auvt-vis-' + tag
    a, b = 'vc' + tag, 'vv' + tag
    try:
        sh('ip', 'netns', 'add', ctl)
        sh('ip', 'netns', 'add', vis)
        sh('ip', 'link', 'add', a, 'type', 'veth', 'peer', 'name', b)
        sh('ip', 'link', 'set', a, 'netns', ctl)
        sh('ip', 'link', 'set', b, 'netns', vis)
        for ns, dev, addr in ((ctl, a, '169.254.77.1/30'), (vis, b, '169.254.77.2/30')):
            sh('ip', '-n', ns, 'addr', 'add', addr, 'dev', dev)
            sh('ip', '-n', ns, 'link', 'set', dev, 'up')
            sh('ip', '-n', ns, 'link', 'set', 'lo', 'up')
            sh('ip', '-n', ns, 'route', 'add', '239.0.0.0/8', 'dev', dev)
    except RuntimeError as e:
        for ns in (ctl, vis):
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
        pytest.fail('cannot make the test hosts (root and iproute2 are needed): %s' % e)
    yield ctl, vis
    for ns in (ctl, vis):
        subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)


def test_vision_on_one_host_the_rest_on_the_other(two_hosts, tmp_path):
    ctl, vis = two_hosts
    url = 'udpm://239.255.76.67:%d?ttl=1' % (34000 + os.getpid() % 1000)
    launch = 'ip netns exec %s' % vis
    cmd = ['ip', 'netns', 'exec', ctl, sys.executable, os.path.join(ROOT, 'script', 'auv-run'),
           '--config', os.path.join(ROOT, 'config', 'sim.conf'),
           '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--warp', '5', '--run', 'two',
           '--logs', str(tmp_path), '--lcm-url', url, '--no-plot',
           '--set', 'launch.frontcam="%s"' % launch, '--set', 'launch.downcam="%s"' % launch]
    seen = {ctl: set(), vis: set()}

    def where_things_run(proc):
        while proc.poll() is None:
            for ns in (ctl, vis):
                pids = subprocess.run(['ip', 'netns', 'pids', ns], capture_output=True, text=True).stdout.split()
                for pid in pids:
                    try:
                        name = os.path.basename(open('/proc/%s/cmdline' % pid, 'rb').read().split(b'\0')[0].decode())
                    except OSError:
                        continue
                    if name:  # a process exiting meanwhile (a zombie) has no command line left
                        seen[ns].add(name)
            time.sleep(0.3)

    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    watcher = threading.Thread(target=where_things_run, args=(proc,), daemon=True)
    watcher.start()
    out, _ = proc.communicate(timeout=600)
    watcher.join(5)
    p = proc
    assert p.returncode == 0, out
    assert 'DropOnBin[90]                  done: dropped on a bin' in out
    assert 'restarts    none' in out
    # The cameras ran on the vision host and nothing else did; the rest on the control host.
    assert seen[vis] == {'auv-camera'}, seen
    assert {'auv-sim', 'auv-dvl', 'auv-propulsion', 'auv-dac', 'auv-behavior'} <= seen[ctl], seen
    assert 'auv-camera' not in seen[ctl]
    assert subprocess.run(['ip', 'netns', 'pids', vis], capture_output=True, text=True).stdout.strip() == ''
