"""The topside console in a real browser (Debian's chromium, driven by playwright): the
demo mission on the simulator seen live, a command refused without the key, an abort
from the page that surfaces the vehicle (the simulator's truth says so), then the
recorded run played back and scrubbed. Judged on message and mission time: the wall
clock only bounds how long a test may wait."""
import os
import subprocess
import sys
import time

import lcm
import pytest

import auv
from simrun import Truth
from topsidekit import Bridge, browser, command, key_set, make_key

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
WARP = 2  # the mission lasts long enough for the page's checks beside a loaded machine
WAIT_MS = 240_000  # what a loaded machine may take; the conditions are on message time


class Live:
    """One simulated demo mission under auv-run, the bridge on its bus, and a page."""

    def __init__(self, tmp, lcm_url):
        self.tmp = tmp
        self.key = make_key(tmp)
        sets = ['--set', key_set(self.key)]
        self.run_dir = tmp / 'live'
        self.truth = Truth(lcm_url)
        self.lc = lcm.LCM(lcm_url)
        self.bridge = Bridge(['--lcm-url', lcm_url] + sets, log_path=str(tmp / 'topside.out'))
        self._browser = browser()
        self.browser = self._browser.__enter__()
        self.page = self.browser.new_page(viewport={'width': 1600, 'height': 1000})
        self.page_errors = []
        self.page.on('pageerror', lambda e: self.page_errors.append(str(e)))
        self.page.goto(self.bridge.url)
        # The mission starts once the page is up: on a loaded machine the browser's start
        # took longer than the whole mission at warp 4.
        self.page.wait_for_function("window.topside && window.topside.mode === 'live'", timeout=WAIT_MS)
        self.run = subprocess.Popen(
            [sys.executable, os.path.join(ROOT, 'script', 'auv-run'), '--config', os.path.join(ROOT, 'config', 'sim.conf'),
             '--mission', os.path.join(ROOT, 'script', 'missions', 'demo.auv'), '--warp', str(WARP), '--run', 'live',
             '--logs', str(tmp), '--lcm-url', lcm_url, '--no-plot'] + sets,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.output = None

    def js(self, expr):
        return self.page.evaluate(expr)

    def wait(self, expr):
        self.page.wait_for_function(expr, timeout=WAIT_MS)

    def finish(self):
        if self.output is None:
            try:
                self.output, _ = self.run.communicate(timeout=300)
            except subprocess.TimeoutExpired:
                self.run.terminate()
                self.output, _ = self.run.communicate()
        return self.run.returncode, self.output

    def close(self):
        self.finish()
        self._browser.__exit__(None, None, None)
        self.bridge.stop()
        self.truth.close()


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    from conftest import _ports  # the module's own bus, from the ports lcm_url hands out
    session = Live(tmp_path_factory.mktemp('topside'), 'udpm://239.255.76.67:%d?ttl=0' % next(_ports))
    yield session
    session.close()


def test_the_page_loads_live(live):
    live.wait("window.topside.mode === 'live' && ['behavior', 'dvl', 'propulsion', 'depth'].every("
              "n => n in window.topside.heartbeats)")
    assert live.page.inner_text('#mode') == 'live'
    # The arming process's ARMING, field by field, once the mission runs.
    live.wait("window.topside.arming !== null && window.topside.arming.state === 3")
    assert 'the mission runs' in live.page.inner_text('#arming')
    assert not live.page.locator('#abort').is_disabled()  # the key is there: commands may be sent
    rows = live.page.inner_text('#health')
    for name in ('behavior', 'dvl', 'propulsion', 'depth'):
        assert name in rows


def test_the_vehicle_moves_on_the_map(live):
    # The map was drawn with a state at least 1.5 m from the first one drawn.
    live.wait("""(() => { const d = window.topside.drawn; if (d.length < 2) return false;
        const a = d[0], b = d[d.length - 1]; return Math.hypot(b[2] - a[2], b[3] - a[3]) > 1.5; })()""")
    first, last = live.js('[window.topside.drawn[0], window.topside.drawn[window.topside.drawn.length - 1]]')
    assert last[0] > first[0]  # later in message time
    pose = live.page.inner_text('#pose')
    assert pose.startswith('t ') and ' x ' in pose and 'depth' in pose
    assert live.page_errors == []


def test_a_frame_with_a_detection_appears(live):
    live.wait("Number(document.querySelector('#cam-down').dataset.detections || 0) >= 1")
    info = live.page.inner_text('#cam-down .info')
    assert 'bin detected' in info or 'bins detected' in info, info
    assert live.js("document.querySelector('#cam-down img').naturalWidth") > 0  # the JPEG decoded and shows
    frame = live.js("window.topside.frames.down")
    assert frame['detections'][0]['kind'] == 'bin' and frame['detections'][0]['score'] > 0


def test_an_unauthenticated_abort_is_refused(live):
    start = live.truth.latest()
    assert start is not None and start.position[2] < -0.5, 'the vehicle is not submerged yet'
    live.lc.publish('COMMAND', command('abort', counter=2 ** 62).encode())                        # no key
    live.lc.publish('COMMAND', command('abort', counter=2 ** 62, key=b'not the key, 32 bytes long!!!!!').encode())
    # The refusals reach the page's error panel, from the behavior process.
    live.wait("window.topside.errors.filter(e => e.process === 'behavior' && e.message.includes('refused \"abort\"')"
              " && e.message.includes('HMAC')).length >= 2")
    # Three seconds of simulated time later the mission goes on, under water.
    later = live.truth.wait(lambda m: m.sim_time > start.sim_time + 3, timeout=WAIT_MS / 1000)
    assert later is not None and later.position[2] < -0.5
    assert live.run.poll() is None
    assert not live.js("window.topside.events.some(e => e.kind === 'command')")


def test_abort_from_the_page_surfaces_the_vehicle(live):
    live.page.click('#abort')
    live.page.click('#abort-yes')
    live.wait("document.querySelector('#notice').textContent.startsWith('abort sent')")
    sent = live.truth.latest()
    assert sent.position[2] < -0.5
    live.wait("window.topside.events.some(e => e.kind === 'command' && e.text.includes('surfacing'))")
    # The simulator's truth: the vehicle comes up to the surface, and the mission ends there.
    up = live.truth.wait(lambda m: m.sim_time > sent.sim_time and m.position[2] > -0.15, timeout=WAIT_MS / 1000)
    assert up is not None
    code, out = live.finish()
    assert code == 3, out
    assert 'status      3' in out
    live.wait("window.topside.events.some(e => e.kind === 'mission_end' && e.text.includes('at the surface'))")
    end = live.truth.latest()
    assert end.position[2] > -0.3  # the mission ended with the vehicle at the surface
    # The queue was dropped: the behaviors after the one aborted never ran.
    events = [e for e in lcm.EventLog(str(live.run_dir / 'mission.lcmlog'), 'r') if e.channel == 'BEHAVIOR_EVENT']
    kinds = [auv.behavior_event_t.decode(e.data) for e in events]
    assert any(e.kind == 'leave' and e.text == 'aborted by the operator' for e in kinds)
    assert not any(e.kind == 'enter' and e.behavior == 'Surface' for e in kinds)


def test_playback_scrubs_to_the_pose_recorded_there(live):
    live.finish()
    log = live.run_dir / 'mission.lcmlog'
    states = []
    for e in lcm.EventLog(str(log), 'r'):
        if e.channel == 'STATE':
            states.append(auv.vehicle_state_t.decode(e.data))
    assert len(states) > 100
    target = states[int(len(states) * 0.4)]
    later = states[int(len(states) * 0.4) + 3]
    when = (target.utime + later.utime) // 2  # between two states: the page shows the earlier
    # The page shows the last STATE in the log at or before that time (two may share a utime).
    shown = [s for s in states if s.utime <= when][-1]
    bridge = Bridge(['--log', str(log)], log_path=str(live.tmp / 'playback.out'))
    try:
        # The session's browser: playwright's sync API drives one at a time.
        page = live.browser.new_page(viewport={'width': 1600, 'height': 1000})
        page.goto(bridge.url)
        page.wait_for_function("window.topside.mode === 'playback' && window.topside.playback", timeout=WAIT_MS)
        assert page.is_visible('#timeline')
        page.locator('#scrub').fill(str(when))  # what dragging the timeline does
        page.wait_for_function("document.querySelector('#pose').dataset.utime === '%d'" % shown.utime,
                               timeout=WAIT_MS)
        pose = page.inner_text('#pose')
        assert ' x %.2f ' % shown.position[0] in pose and ' y %.2f ' % shown.position[1] in pose, pose
        assert 'depth %.2f m' % shown.depth in pose, pose
        # Play at 4 times: the shown time moves on from there; pause stops it.
        page.select_option('#speed', '4')
        page.wait_for_function("window.topside.playback.speed === 4", timeout=WAIT_MS)
        page.click('#play')
        page.wait_for_function("window.topside.state && window.topside.state.utime > %d" % (when + 3_000_000),
                               timeout=WAIT_MS)
        page.click('#play')
        page.wait_for_function("window.topside.playback.playing === false", timeout=WAIT_MS)
        stopped = page.evaluate("window.topside.playback.time")
        page.wait_for_timeout(1000)
        assert page.evaluate("window.topside.playback.time") == stopped
        assert not page.locator('#abort').is_enabled()  # nothing to command in a playback
    finally:
        bridge.stop()


def test_the_aborted_run_replays_identically(live):
    """The abort went through the behavior's ticks: a replay of the log decides the same
    (the refused commands too: never named by a tick, never acted on)."""
    live.finish()
    p = subprocess.run([sys.executable, os.path.join(ROOT, 'script', 'auv-replay'), str(live.run_dir / 'mission.lcmlog')],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.startswith('identical (')
