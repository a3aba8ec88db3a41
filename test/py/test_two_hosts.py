"""Two computers on one machine: two network namespaces joined by a veth pair, LCM at
ttl=1 between them. The cameras and their vision run on one 'host', everything else on
the other; the demo mission completes.

The hosts are made without root: the test runs in a user namespace of its own with a
network of its own (userns.py); that network is the control host, and a process started
there with `unshare --net` holds the vision host's. Components reach the vision host
through `nsenter --net` as their launcher."""
import json
import os
import subprocess
import sys
import threading
import time

from userns import in_namespaces

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def sh(*cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, '%s: %s' % (' '.join(cmd), p.stderr.strip())


def netns_of(pid):
    try:
        return os.readlink('/proc/%s/ns/net' % pid)
    except OSError:
        return None


def program_of(pid):
    try:
        return os.path.basename(open('/proc/%s/cmdline' % pid, 'rb').read().split(b'\0')[0].decode())
    except OSError:
        return ''  # gone meanwhile


def processes_in(ns):
    """{pid: program} of the processes whose network namespace is ns."""
    out = {}
    for pid in os.listdir('/proc'):
        if pid.isdigit() and netns_of(pid) == ns:
            out[pid] = program_of(pid)
    return out


def mission_across_two_hosts(tmp_path):
    """In the test's own user and network namespaces (the control host)."""
    vis_holder = subprocess.Popen(['unshare', '--net', 'sleep', '3600'])
    try:
        deadline = time.monotonic() + 10
        ctl_ns = netns_of(os.getpid())
        while netns_of(vis_holder.pid) in (None, ctl_ns):
            assert time.monotonic() < deadline, 'the vision host\'s network did not come up'
            time.sleep(0.01)
        vis_ns = netns_of(vis_holder.pid)
        enter_vis = ['nsenter', '--net=/proc/%d/ns/net' % vis_holder.pid]
        sh('ip', 'link', 'add', 'vc', 'type', 'veth', 'peer', 'name', 'vv')
        sh('ip', 'link', 'set', 'vv', 'netns', str(vis_holder.pid))
        for prefix, dev, addr in (([], 'vc', '169.254.77.1/30'), (enter_vis, 'vv', '169.254.77.2/30')):
            sh(*prefix, 'ip', 'addr', 'add', addr, 'dev', dev)
            sh(*prefix, 'ip', 'link', 'set', dev, 'up')
            sh(*prefix, 'ip', 'link', 'set', 'lo', 'up')
            sh(*prefix, 'ip', 'route', 'add', '239.0.0.0/8', 'dev', dev)

        url = 'udpm://239.255.76.67:%d?ttl=1' % (34000 + os.getpid() % 1000)
        launch = ' '.join(enter_vis)
        cmd = [sys.executable, os.path.join(ROOT, 'script', 'auv-run'),
               '--config', os.path.join(ROOT, 'config', 'sim.conf'),
               '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--warp', '5', '--run', 'two',
               '--logs', str(tmp_path), '--lcm-url', url, '--no-plot',
               '--set', 'launch.frontcam="%s"' % launch, '--set', 'launch.downcam="%s"' % launch]
        seen = {'ctl': set(), 'vis': set()}

        def where_things_run(proc):
            while proc.poll() is None:
                for host, ns in (('ctl', ctl_ns), ('vis', vis_ns)):
                    for pid, name in processes_in(ns).items():
                        # the holder, and a process exiting meanwhile (a zombie has no command line)
                        if name and int(pid) != vis_holder.pid:
                            seen[host].add(name)
                time.sleep(0.3)

        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        watcher = threading.Thread(target=where_things_run, args=(proc,), daemon=True)
        watcher.start()
        out, _ = proc.communicate(timeout=600)
        watcher.join(5)
        left = {pid: name for pid, name in processes_in(vis_ns).items() if int(pid) != vis_holder.pid}
        return {'returncode': proc.returncode, 'out': out, 'seen': {k: sorted(v) for k, v in seen.items()},
                'left_on_vis': left}
    finally:
        vis_holder.kill()
        vis_holder.wait()


def test_vision_on_one_host_the_rest_on_the_other(tmp_path):
    r = in_namespaces(mission_across_two_hosts, tmp_path, net=True)
    out, seen = r['out'], {k: set(v) for k, v in r['seen'].items()}
    assert r['returncode'] == 0, out
    assert 'DropOnBin[90]                  done: dropped on a bin' in out
    assert 'restarts    none' in out
    # The cameras ran on the vision host and nothing else did; the rest on the control host.
    assert seen['vis'] == {'auv-camera'}, json.dumps(r['seen'])
    assert {'auv-sim', 'auv-dvl', 'auv-propulsion', 'auv-dac', 'auv-behavior'} <= seen['ctl'], r['seen']
    assert 'auv-camera' not in seen['ctl']
    assert r['left_on_vis'] == {}, r['left_on_vis']
