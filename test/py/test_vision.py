"""auv-vision bins: one JSON object a line per image, in the issue's form, on
frames from the generator with known answers; bad input named and skipped;
the generator deterministic from its seed."""
import hashlib
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def frames(tmp_path, bin_path):
    d = tmp_path / 'frames'
    d.mkdir()
    subprocess.run([bin_path('vision-gen'), '--out', str(d), '--count', '12', '--seed', '21'], check=True)
    return d, [json.loads(line) for line in open(d / 'labels.jsonl')]


def run(bin_path, *args):
    return subprocess.run([bin_path('vision'), 'bins', *map(str, args)], capture_output=True, text=True)


def test_json_lines_with_known_answers(bin_path, frames):
    d, labels = frames
    files = [d / l['file'] for l in labels]
    for extra in ([], ['--baseline']):
        r = run(bin_path, *extra, *files)
        assert r.returncode == 0, r.stderr
        lines = [json.loads(line) for line in r.stdout.splitlines()]
        assert [l['file'] for l in lines] == [str(f) for f in files]
        found = 0
        for line, truth in zip(lines, labels):
            assert set(line) == {'file', 'bins', 'ms', 'cpu_ms'}
            assert line['ms'] >= 0
            for b in line['bins']:
                assert set(b) == {'center_px', 'corners_px', 'angle_deg', 'score'}
                assert len(b['center_px']) == 2 and len(b['corners_px']) == 4
                assert all(len(c) == 2 for c in b['corners_px'])
                assert -90 <= b['angle_deg'] < 90 and 0 < b['score'] <= 1
            for t in (t for t in truth['bins'] if t['full']):
                near = [b for b in line['bins'] if np.hypot(*np.subtract(b['center_px'], t['center_px'])) < 4]
                if not extra:
                    assert len(near) == 1, '%s: bin at %s not found' % (truth['file'], t['center_px'])
                found += len(near)
            # Nothing where there is no bin.
            for b in line['bins']:
                assert any(np.hypot(*np.subtract(b['center_px'], t['center_px'])) < 20 for t in truth['bins'])
        assert found > 0


def test_trace_adds_each_regions_fate(bin_path, frames):
    """--trace: the same detections, and each region of an interior's size with the
    step that dropped it; every bin found has a region traced as found at its centre."""
    d, labels = frames
    files = [d / l['file'] for l in labels]
    plain = [json.loads(line) for line in run(bin_path, *files).stdout.splitlines()]
    r = run(bin_path, '--trace', *files)
    assert r.returncode == 0, r.stderr
    fates = {'too large', 'too bright', 'not star-shaped', 'few rays', 'few sides', 'coverage', 'no corners',
             'corners far', 'out of view', 'fill', 'bin model', 'closed by ridges', 'found'}
    seen = set()
    for line, before in zip(map(json.loads, r.stdout.splitlines()), plain):
        assert line['bins'] == before['bins']
        assert set(line) == {'file', 'bins', 'ms', 'cpu_ms', 'regions'}
        for g in line['regions']:
            assert set(g) == {'center_px', 'pixels', 'fate'} and g['fate'] in fates and g['pixels'] >= 1500
            seen.add(g['fate'])
        for b in line['bins']:
            assert any(g['fate'] == 'found' and np.hypot(*np.subtract(g['center_px'], b['center_px'])) < 10
                       for g in line['regions']), '%s: no region traced as found at %s' % (line['file'], b['center_px'])
    assert 'found' in seen and len(seen) >= 3, seen
    r = run(bin_path, '--trace', '--baseline', files[0])
    assert r.returncode == 64 and r.stdout == '' and '--trace' in r.stderr


def test_picture_shows_the_barriers_the_regions_and_the_bins(bin_path, frames, tmp_path):
    """--picture DIR: DIR/NAME.png, the frame with each bin found outlined in green, each
    traced region's centre marked (green where found), and the barriers between regions in
    red: the interior's ring among them, between a bin's centre and its outline."""
    import cv2
    d, labels = frames
    pics = tmp_path / 'pics'
    pics.mkdir()
    files = [d / l['file'] for l in labels]
    r = run(bin_path, '--picture', pics, *files)
    assert r.returncode == 0, r.stderr
    checked = 0
    for line, f in zip(map(json.loads, r.stdout.splitlines()), files):
        assert 'regions' in line  # --picture traces
        frame = cv2.imread(str(f))
        pic = cv2.imread(str(pics / (f.stem + '.png')))
        assert pic is not None and pic.shape == frame.shape, f
        red = np.all(pic == (0, 0, 255), axis=2) & ~np.all(frame == (0, 0, 255), axis=2)
        green = np.all(pic == (0, 255, 0), axis=2)
        assert red.mean() > 0.01, '%s: no barriers drawn' % f
        for b in line['bins']:
            corners, centre = np.array(b['corners_px']), np.array(b['center_px'])
            for k in range(4):
                mid = (corners[k] + corners[(k + 1) % 4]) / 2
                x, y = np.round(mid).astype(int)
                if not (2 <= x < pic.shape[1] - 2 and 2 <= y < pic.shape[0] - 2):
                    continue
                assert green[y - 2:y + 3, x - 2:x + 3].any(), '%s: side %d of %s not outlined' % (f, k, centre)
                # The interior's edge, a barrier, lies between the centre and the outline.
                ray = [np.round(centre + t * (mid - centre)).astype(int) for t in np.linspace(0.3, 0.97, 60)]
                assert any(red[py - 1:py + 2, px - 1:px + 2].any() for px, py in ray), \
                    '%s: no barrier between the centre %s and side %d' % (f, centre, k)
                checked += 1
        for g in line['regions']:
            if g['fate'] == 'found':
                x, y = np.round(g['center_px']).astype(int)
                assert green[y, x], '%s: found region at %s not marked' % (f, g['center_px'])
    assert checked >= 8
    # A picture that cannot be written is named, and the detections still printed.
    r = run(bin_path, '--picture', tmp_path / 'no' / 'such', files[0])
    assert r.returncode == 1 and str(files[0]) in r.stderr and 'picture' in r.stderr
    assert json.loads(r.stdout)['file'] == str(files[0])
    r = run(bin_path, '--picture', pics, '--baseline', files[0])
    assert r.returncode == 64 and r.stdout == '' and '--picture' in r.stderr


def test_bad_input_is_named_and_skipped(bin_path, frames, tmp_path):
    d, labels = frames
    junk = tmp_path / 'junk.jpg'
    junk.write_bytes(b'\xff\xd8\xff\xe0 not really')
    good = d / labels[0]['file']
    r = run(bin_path, junk, tmp_path / 'missing.png', good)
    assert r.returncode == 1
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    assert [l['file'] for l in lines] == [str(junk), str(tmp_path / 'missing.png'), str(good)]
    assert lines[0]['bins'] == [] and 'error' in lines[0]
    assert 'ms' in lines[2] and 'error' not in lines[2]
    assert str(junk) in r.stderr and 'missing.png' in r.stderr
    # Names that need escaping stay valid JSON.
    odd = tmp_path / 'a "quoted" \\ name.jpg'
    odd.write_bytes(good.read_bytes())
    r = run(bin_path, odd)
    assert json.loads(r.stdout)['file'] == str(odd)


def test_options(bin_path, frames):
    d, labels = frames
    f = d / labels[0]['file']
    assert run(bin_path, '--set', 'scale=1', f).returncode == 0
    for bad in (['--set', 'no_such=1'], ['--set', 'scale'], ['--set', 'scale=x'], ['--nope']):
        r = run(bin_path, *bad, f)
        assert r.returncode == 64 and r.stdout == ''
    r = subprocess.run([bin_path('vision')], capture_output=True, text=True)
    assert r.returncode == 64 and 'usage' in r.stderr


def test_params_prints_every_parameter_as_documented(bin_path):
    """auv-vision params: every parameter by name with its value; --set changes one
    and is checked as bins' is; and each, with its default, is in docs/vision.md's
    table of parameters (so the table cannot fall behind the code)."""
    r = subprocess.run([bin_path('vision'), 'params'], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    params = json.loads(r.stdout)
    assert params['scale'] == 0.5 and params['rays'] == 72 and params['bin_border'] == 0.08
    r = subprocess.run([bin_path('vision'), 'params', '--set', 'scale=1', '--set', 'rays=36'],
                       capture_output=True, text=True)
    assert json.loads(r.stdout) == dict(params, scale=1, rays=36)
    for bad in (['--set', 'no_such=1'], ['--set', 'scale=x'], ['extra']):
        r = subprocess.run([bin_path('vision'), 'params', *bad], capture_output=True, text=True)
        assert r.returncode == 64 and r.stdout == '' and bad[-1] in r.stderr
    doc = (ROOT / 'docs' / 'vision.md').read_text()
    table = doc.split('### Parameters', 1)[1].split('\n## ', 1)[0]
    documented = {}
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip('|').split('|')]
        if len(cells) < 3 or not cells[0].startswith('`'):
            continue
        names = [n.strip(' `') for n in cells[0].split(',')]
        defaults = [float(v) for v in cells[1].split(',')]
        assert len(names) == len(defaults), row
        documented.update(zip(names, defaults))
    assert documented.keys() == params.keys(), set(documented) ^ set(params)
    for name, value in params.items():
        assert documented[name] == pytest.approx(value), name


def test_generator_is_deterministic(bin_path, tmp_path):
    digests = []
    for k in range(2):
        d = tmp_path / ('g%d' % k)
        d.mkdir()
        subprocess.run([bin_path('vision-gen'), '--out', str(d), '--count', '3', '--seed', '5'], check=True)
        digests.append([hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())])
    assert digests[0] == digests[1]
    d = tmp_path / 'other'
    d.mkdir()
    subprocess.run([bin_path('vision-gen'), '--out', str(d), '--count', '3', '--seed', '6'], check=True)
    assert [hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())] != digests[0]


def bench_vision_module(name):
    """bench/vision/NAME loaded by its path (bench/vision is no package; `run`, the
    benchmark, has no .py)."""
    import importlib.machinery
    import importlib.util
    loader = importlib.machinery.SourceFileLoader(name.replace('.', '_') + '_t', str(ROOT / 'bench' / 'vision' / name))
    module = importlib.util.module_from_spec(importlib.util.spec_from_loader(loader.name, loader))
    loader.exec_module(module)
    return module


@pytest.mark.parametrize('renderer', ['render2.py', 'render3.py'])
def test_python_renderer_is_deterministic_and_labels_its_conditions(tmp_path, renderer):
    """bench/vision/render2.py (the second validation set's renderer) and render3.py
    (the held-out set's): the same seed gives the same frames and labels, another
    seed others; every frame carries the conditions the benchmark groups by, and each
    bin's centre lies inside its corners."""
    import os
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    script = os.path.join(root, 'bench', 'vision', renderer)
    digests = []
    for name, seed in (('a', 4), ('b', 4), ('c', 5)):
        d = tmp_path / name
        subprocess.run([sys.executable, script, '--out', str(d), '--count', '3', '--seed', str(seed)], check=True)
        digests.append([hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())])
    assert digests[0] == digests[1] and digests[0] != digests[2]
    labels = [json.loads(line) for line in open(tmp_path / 'a' / 'labels.jsonl')]
    assert len(labels) == 3
    for l in labels:
        assert {'altitude', 'turbidity', 'light', 'palette', 'blur_px', 'quality', 'bins'} <= set(l)
        assert 1.0 <= l['altitude'] <= 3.5 and 0 <= l['turbidity'] <= 1.0
        for b in l['bins']:
            c = np.array(b['corners_px'])
            assert np.allclose(c.mean(axis=0), b['center_px'], atol=0.05 * np.ptp(c, axis=0).max() + 1)


def test_held_out_renderer_draws_its_bins_where_it_labels_them(tmp_path):
    """bench/vision/render3.py: in its clear frames each bin fully in view is where
    its label says: the interior (the label's corners shrunk to the interior's
    proportions) darker than the white border around it, in every frame looked at."""
    import cv2
    r3 = bench_vision_module('render3.py')
    checked = 0
    for i in range(40):
        line = r3.frame(i, 4, str(tmp_path))
        if line['turbidity'] >= 0.15 or line['lighting'] != 'sun':
            continue
        grey = cv2.cvtColor(cv2.imread(str(tmp_path / line['file'])), cv2.COLOR_BGR2GRAY).astype(float)
        for b in (b for b in line['bins'] if b['full']):
            c, corners = np.array(b['center_px']), np.array(b['corners_px'])
            long_ = np.linalg.norm(corners[0] - corners[1]) > np.linalg.norm(corners[1] - corners[2])

            def mask(f_long, f_short):
                # corners[0] -> [1] runs along the bin's length (render2's rect_corners)
                u, v = (corners[0] - corners[1]) / 2, (corners[1] - corners[2]) / 2
                pts = [c + sx * f_long * u + sy * f_short * v for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
                m = np.zeros(grey.shape, np.uint8)
                cv2.fillConvexPoly(m, np.round(np.array(pts)).astype(np.int32), 1)
                return m.astype(bool)
            assert long_
            interior = mask(0.7 * 0.75 / 0.91, 0.7 * 0.45 / 0.61)
            band = mask(0.96, 0.94) & ~mask((0.91 - 0.08) / 0.91, (0.61 - 0.08) / 0.61)
            assert grey[interior].mean() + 40 < grey[band].mean(), (line['file'], b)
            checked += 1
        if checked >= 4:
            break
    assert checked >= 4


def test_borderless_twin_differs_from_its_frame_only_by_the_borders(tmp_path):
    """bench/vision/render2.py's twin (what bench/vision/twins.py weighs): the same frame
    with the bins' white borders left out. It keeps the frame's labels and everything
    away from the bins (up to the exposure, which follows the frame's mean), and it
    differs where the borders were; twins.py gives each bin in view its d' and a bin
    partly out of view none."""
    import cv2
    twins = bench_vision_module('twins.py')
    r2 = twins.render2
    def one_small_bin(i):  # a frame whose only bin is fully in view, seen from high up
        line = r2.frame(i, 4, None, noise=False)[0]
        return len(line['bins']) == 1 and line['bins'][0]['full'] and line['altitude'] > 2.5
    index = next(i for i in range(60) if one_small_bin(i))
    written = r2.frame(index, 4, str(tmp_path))
    line, seen, variance = r2.frame(index, 4, None, noise=False)
    twin_line, twin, _ = r2.frame(index, 4, None, borders=False, noise=False)
    assert line == written == twin_line
    assert seen.shape == twin.shape == variance.shape == (480, 640, 3) and (variance > 0).all()
    diff = np.abs(np.clip(seen, 0, 255) - np.clip(twin, 0, 255)) @ twins.GREY
    bin_ = next(b for b in line['bins'] if b['full'])
    c = np.array(bin_['center_px'])

    def inside(f):
        m = np.zeros(diff.shape, np.uint8)
        pts = [c + f * (np.array(p) - c) for p in bin_['corners_px']]
        cv2.fillConvexPoly(m, np.round(np.array(pts) * 16).astype(np.int32), 1, cv2.LINE_8, 4)
        return m.astype(bool)
    band = inside(1.0) & ~inside(0.8)  # the white border is 0.08 of 0.61 across, each side
    far = ~inside(2.0)
    assert far.sum() > 100000
    assert diff[band].mean() > 5 * diff[far].mean() + 1, (diff[band].mean(), diff[far].mean())
    _, d = twins.detectability(4, index)
    assert [x is None for x in d] == [not b['full'] for b in line['bins']]
    assert all(x > 0 for x in d if x is not None)


def test_benchmark_names_where_each_missed_bin_was_lost(capsys):
    """bench/vision/run's attribution of a miss (its `--misses` list and the counts
    by step): the traced region nearest the bin's centre, within half its short side
    and no larger than twice its interior, gives the step; a region farther off or
    as large as the floor does not, and the bin has no region of its own."""
    run = bench_vision_module('run')
    # A bin 100 x 60 px at (200, 150); its interior's share of its area from the bin's
    # default dimensions (0.75 x 0.45 of 0.91 x 0.61).
    corners = [[150, 120], [250, 120], [250, 180], [150, 180]]
    share = 0.75 * 0.45 / (0.91 * 0.61)
    interior = share * 100 * 60
    frame = {'file': 'f.jpg', 'turbidity': 0.7, 'light': 0.6, 'palette': 'white', 'blur_px': 3.0,
             'altitude': 3.1, 'bins': [{'center_px': [200, 150], 'corners_px': corners, 'full': True}]}

    def traced(*regions):
        return {'f.jpg': {'regions': [{'center_px': c, 'pixels': n, 'fate': fate} for c, n, fate in regions]}}

    assert run.fate_of(frame, 0, traced(([205, 152], interior, 'coverage'), ([260, 150], interior, 'bin model')),
                       share) == 'coverage'
    assert run.fate_of(frame, 0, traced(([231, 150], interior, 'coverage')), share) == 'no region of its own'
    assert run.fate_of(frame, 0, traced(([200, 150], 2.5 * interior, 'too large')), share) == 'no region of its own'
    scored = [{'missed': [0], 'fp': 2}]
    assert run.where_lost([frame], scored, traced(([201, 149], interior, 'bin model')), share) == {'bin model': 1}
    run.list_misses([frame], scored, traced(([201, 149], interior, 'bin model')), share)
    out = capsys.readouterr().out.splitlines()
    assert out == ['  missed f.jpg at (200, 150): bin model; turbidity 0.7 light 0.6 palette white blur_px 3.0 '
                   'altitude 3.1',
                   '  false positives in f.jpg: 2; turbidity 0.7 light 0.6 palette white blur_px 3.0 altitude 3.1']


@pytest.mark.parametrize('renderer, seed, index', [('render2.py', 23, 344), ('render3.py', 6, 419)])
def test_border_light_within_its_band_in_clear_water(bin_path, tmp_path, renderer, seed, index):
    """max_peak_bands (docs/vision.md, step 8): a frame of each of two renderers not
    lib/scene (at tuning seeds: render2's a dark sheet the bin's size on pale blue tiles
    in water of 0.21/m, render3's one on white tiles under the lamp, 0.36/m, beside two
    bins) holds a borderless dark patch whose floor beside it goes on brightening past a
    band's width, which passes the border's step as a bin. With the rule off it is reported as a bin; with the
    defaults it is not, and every bin of the frame in full view is found either way."""
    label = bench_vision_module(renderer).frame(index, seed, str(tmp_path))
    assert any(b['full'] for b in label['bins']), \
        'the frame no longer holds a bin in full view: the test no longer tests it'
    score = bench_vision_module('run').score_frame  # scored as the benchmark scores
    scored = {}
    for name, extra in (('defaults', []), ('rule off', ['--set', 'max_peak_bands=0'])):
        r = run(bin_path, *extra, tmp_path / label['file'])
        assert r.returncode == 0, r.stderr
        result = json.loads(r.stdout)
        scored[name] = score(label, result)
        assert scored[name]['missed'] == [], (name, result['bins'])
    assert scored['rule off']['fp'] >= 1, 'the patch is no bin without the rule either: the test no longer tests it'
    assert scored['defaults']['fp'] == 0


@pytest.mark.parametrize('renderer, seed, index', [('render2.py', 23, 143), ('render3.py', 6, 314)])
def test_rounded_corners_count_toward_the_coverage(bin_path, tmp_path, renderer, seed, index):
    """coverage_corner_px (docs/vision.md, step 7): a frame of each of two renderers not
    lib/scene (at tuning seeds: render2's a bin in water of 0.93/m over mixed tiles,
    render3's three bins in water of 0.66/m over grey ones) holds a bin whose interior's
    corners the scatter has rounded, so that the boundary there falls on short segments
    that are none of the four sides. Without the rule that bin fails the coverage; with
    the defaults every bin in full view is found, and no false one."""
    label = bench_vision_module(renderer).frame(index, seed, str(tmp_path))
    score = bench_vision_module('run').score_frame
    scored = {}
    for name, extra in (('defaults', []), ('rule off', ['--set', 'coverage_corner_px=0'])):
        r = run(bin_path, *extra, tmp_path / label['file'])
        assert r.returncode == 0, r.stderr
        scored[name] = score(label, json.loads(r.stdout))
        assert scored[name]['fp'] == 0, (name, r.stdout)
    assert scored['rule off']['missed'], 'every bin is found without the rule: the test no longer tests it'
    assert scored['defaults']['missed'] == []


def test_benchmark_names_a_missing_program_and_an_unknown_set(bin_path, tmp_path):
    """bench/vision/run with a build that holds no auv-vision (make not run, or --build
    naming another folder) stops with a line naming the program, and with --sets naming
    no set, a line naming it and the sets there are; neither draws a set."""
    build = tmp_path / 'build'
    (build / 'bin').mkdir(parents=True)
    bench = str(ROOT / 'bench' / 'vision' / 'run')
    r = subprocess.run([sys.executable, bench, '--build', str(build), '--sets', 'render2', '--seed', '99',
                        '--count', '1'], capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip() == f"{build / 'bin' / 'auv-vision'}: no such program: build it first (make), " \
                               "or name the build with --build", r.stderr
    (build / 'bin' / 'auv-vision').symlink_to(pathlib.Path(bin_path('vision')).resolve())
    r = subprocess.run([sys.executable, bench, '--build', str(build), '--sets', 'scene', '--seed', '99',
                        '--count', '1'], capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip().startswith(f"{build / 'bin' / 'auv-vision-gen'}: no such program"), r.stderr
    r = subprocess.run([sys.executable, bench, '--build', str(build), '--sets', 'render2,scenes', '--seed', '99',
                        '--count', '1'], capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip() == '--sets: no set named scenes (the sets: scene, render2, render3)', r.stderr
    assert not (build / 'bench').exists()


def test_benchmark_without_the_renderers_modules_says_which_interpreter(bin_path, tmp_path):
    """bench/vision/run drawing a Python renderer's set under an interpreter that has no
    numpy or OpenCV (here the tests' own with its site-packages off) stops with a line
    naming the set, the interpreter and the .venv to use, and leaves no half-made set."""
    build = tmp_path / 'build'
    (build / 'bin').mkdir(parents=True)
    (build / 'bin' / 'auv-vision').symlink_to(pathlib.Path(bin_path('vision')).resolve())
    r = subprocess.run([sys.executable, '-S', str(ROOT / 'bench' / 'vision' / 'run'), '--build', str(build),
                        '--sets', 'render2', '--seed', '99', '--count', '1'], capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith('render2: ' + sys.executable + ' cannot draw the set (No module'), r.stderr
    assert '.venv/bin/python' in r.stderr
    assert not (build / 'bench' / 'vision' / 'render2-99-1').exists()
