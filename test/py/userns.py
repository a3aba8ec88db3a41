"""Running part of a test in namespaces of its own, as any user: a forked child enters a new
user namespace (the caller's uid mapped to root inside it, which gives it the privileges
that a network or a mount of its own needs, and nothing outside), and a new network and/or
mount namespace. The tests that make test hosts or a small filesystem use it, so that they
pass as root and as an ordinary user alike (docs/development.md).

in_namespaces(fn, *args, net=False, mount=False) runs fn(*args) in the child and returns
what it returned, or raises what it raised (an assertion keeps its message). Where the
kernel forbids user namespaces, it fails the test with the reason and the sysctl to look at."""
import ctypes
import multiprocessing
import os
import traceback

import pytest

CLONE_NEWNS = 0x00020000
CLONE_NEWUSER = 0x10000000
CLONE_NEWNET = 0x40000000


def _enter(net, mount):
    uid, gid = os.getuid(), os.getgid()
    libc = ctypes.CDLL(None, use_errno=True)
    flags = CLONE_NEWUSER | (CLONE_NEWNET if net else 0) | (CLONE_NEWNS if mount else 0)
    if libc.unshare(flags) != 0:
        err = ctypes.get_errno()
        raise OSError(err, 'unshare(CLONE_NEWUSER%s%s): %s' % (
            '|CLONE_NEWNET' if net else '', '|CLONE_NEWNS' if mount else '', os.strerror(err)))
    with open('/proc/self/setgroups', 'w') as f:
        f.write('deny')
    with open('/proc/self/uid_map', 'w') as f:
        f.write('0 %d 1' % uid)
    with open('/proc/self/gid_map', 'w') as f:
        f.write('0 %d 1' % gid)


def _child(conn, fn, args, net, mount):
    try:
        try:
            _enter(net, mount)
        except OSError as e:
            conn.send(('unavailable', str(e)))
            return
        conn.send(('ok', fn(*args)))
    except BaseException as e:  # noqa: B902 - everything goes back to the test
        try:
            conn.send(('raised', e))
        except Exception:
            conn.send(('raised', AssertionError(traceback.format_exc())))
    finally:
        conn.close()


def _why_forbidden():
    hints = []
    for path in ('/proc/sys/user/max_user_namespaces', '/proc/sys/kernel/unprivileged_userns_clone',
                 '/proc/sys/kernel/apparmor_restrict_unprivileged_userns'):
        try:
            hints.append('%s = %s' % (path, open(path).read().strip()))
        except OSError:
            pass
    return '; '.join(hints)


def in_namespaces(fn, *args, net=False, mount=False, timeout=900):
    # fork, not spawn: the child is this test's process, single-threaded after the fork,
    # which unshare(CLONE_NEWUSER) needs.
    ctx = multiprocessing.get_context('fork')
    parent, child = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_child, args=(child, fn, args, net, mount))
    p.start()
    child.close()
    if not parent.poll(timeout):
        p.kill()
        p.join()
        pytest.fail('the part of the test run in its own namespaces did not finish in %d s' % timeout)
    try:
        kind, value = parent.recv()
    except EOFError:
        p.join()
        pytest.fail('the part of the test run in its own namespaces died (exit %s)' % p.exitcode)
    p.join()
    if kind == 'unavailable':
        pytest.fail('this kernel refuses a user namespace to this user (%s); the test needs one to make '
                    'its own network or filesystem without root (%s)' % (value, _why_forbidden()))
    if kind == 'raised':
        raise value
    return value
