"""Regression: the decodes of every captured device file, against the expected
decodes checked in under test/regress/, and against an independent decoder
written here from the protocol documents (docs/protocols/pd0.md, altimeter.md)."""
import json
import os
import struct
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data"
REGRESS = REPO / "test" / "regress"
BIN = Path(os.environ.get("AUV_BUILD", REPO / "build")) / "bin"

# Every checked-in expected decode names its capture: a capture that is missing fails
# (test_every_capture_has_its_expected_decode), it is never skipped.
DVL_FILES = sorted(p.name[:-len(".jsonl")] for p in (REGRESS / "dvl").glob("*.jsonl"))
ALT_FILES = sorted(p.name[:-len(".jsonl")] for p in (REGRESS / "altimeter").glob("*.jsonl"))
# Facts about the captures from data/README.md.
DVL_ENSEMBLES = {"RDI_withBT.000": 1721, "winriver01.PD0": 262, "RDI_test01.000": 22}
COORDS = {"RDI_withBT.000": "earth", "winriver01.PD0": "ship", "RDI_test01.000": "beam"}


def dump(tool, path):
    out = subprocess.run([str(BIN / tool), "--dump", str(path)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def reference_pd0(data):
    """Walks the capture the slow, obvious way: every 7F 7F whose checksum holds."""
    i = 0
    while i + 4 <= len(data):
        if data[i] != 0x7F or data[i + 1] != 0x7F:
            i += 1
            continue
        n = struct.unpack_from("<H", data, i + 2)[0]
        if i + n + 2 > len(data) or sum(data[i:i + n]) & 0xFFFF != struct.unpack_from("<H", data, i + n)[0]:
            i += 1
            continue
        nt = data[i + 5]
        offs = struct.unpack_from("<%dH" % nt, data, i + 6)
        blocks = {}
        for k, o in enumerate(offs):
            end = min([x for x in offs if x > o] + [n])
            blocks.setdefault(struct.unpack_from("<H", data, i + o)[0], data[i + o:i + end])
        yield blocks
        i += n + 2


def expected_record(blocks):
    fl, vl = blocks[0x0000], blocks[0x0080]
    rec = {
        "ensemble": struct.unpack_from("<H", vl, 2)[0] | vl[11] << 16,
        "coord": ["beam", "instrument", "ship", "earth"][(fl[25] >> 3) & 3],
        "heading_deg": struct.unpack_from("<H", vl, 18)[0] / 100,
        "pitch_deg": struct.unpack_from("<h", vl, 20)[0] / 100,
        "roll_deg": struct.unpack_from("<h", vl, 22)[0] / 100,
    }
    bt = blocks.get(0x0600)
    if bt is not None:
        vel = struct.unpack_from("<4h", bt, 24)
        rng = [struct.unpack_from("<H", bt, 16 + 2 * b)[0] | bt[77 + b] << 16 for b in range(4)]
        rec["bt_velocity_mps"] = [None if v == -32768 else v / 1000 for v in vel]
        rec["bt_range_m"] = [None if r == 0 else r / 100 for r in rng]
    return rec


def close(a, b):
    if isinstance(a, list):
        return len(a) == len(b) and all(close(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and abs(a - b) < 1e-9
    return a == b


@pytest.mark.parametrize("name", DVL_FILES)
def test_dvl_dump_matches_checked_in_decode(name):
    got = dump("auv-dvl", DATA / "dvl" / name)
    want = (REGRESS / "dvl" / (name + ".jsonl")).read_text().splitlines()
    assert len(got) == len(want)
    for n, (g, w) in enumerate(zip(got, want)):
        assert json.loads(g) == json.loads(w), f"{name}: line {n + 1}"


@pytest.mark.parametrize("name", DVL_FILES)
def test_dvl_dump_matches_independent_decoder(name):
    got = [json.loads(line) for line in dump("auv-dvl", DATA / "dvl" / name)]
    ref = [expected_record(b) for b in reference_pd0((DATA / "dvl" / name).read_bytes())]
    assert len(got) == len(ref)
    if name in DVL_ENSEMBLES:
        assert len(got) == DVL_ENSEMBLES[name]
    for g, r in zip(got, ref):
        assert set(g) == set(r)
        for key in r:
            assert close(g[key], r[key]), (name, g["ensemble"], key, g[key], r[key])
    if name in COORDS:
        assert {g["coord"] for g in got} == {COORDS[name]}


def test_every_capture_has_its_expected_decode():
    """data/ and test/regress/ agree: each recording has its expected decode and each
    expected decode its recording (data/README.md lists them)."""
    for kind, names in (("dvl", DVL_FILES), ("altimeter", ALT_FILES)):
        on_disk = sorted(p.name for p in (DATA / kind).iterdir())
        assert on_disk == names, (kind, on_disk, names)
    assert set(DVL_ENSEMBLES) == set(DVL_FILES)


def test_dvl_bottom_track_presence():
    """withBT has bottom track in every ensemble, test01 in none, and winriver's
    34 ensembles with vendor blocks (0x2022, 0x2101) decode like the others."""
    for name, every in (("RDI_withBT.000", True), ("RDI_test01.000", False), ("winriver01.PD0", True)):
        got = [json.loads(line) for line in dump("auv-dvl", DATA / "dvl" / name)]
        assert all(("bt_velocity_mps" in g) == every for g in got)
    blocks = list(reference_pd0((DATA / "dvl" / "winriver01.PD0").read_bytes()))
    vendor = [b for b in blocks if 0x2022 in b or 0x2101 in b]
    assert len(vendor) == 34
    sizes = {sum(len(x) for x in b.values()) for b in blocks}
    assert len(sizes) > 1  # the sizes really vary


@pytest.mark.parametrize("name", ALT_FILES)
def test_altimeter_dump_matches_checked_in_decode(name):
    got = dump("auv-altimeter", DATA / "altimeter" / name)
    want = (REGRESS / "altimeter" / (name + ".jsonl")).read_text().splitlines()
    assert [json.loads(x) for x in got] == [json.loads(x) for x in want]


def reference_nmea_altitudes(text):
    out = []
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith("$") or "*" not in line:
            continue
        body, _, cs = line[1:].partition("*")
        x = 0
        for c in body.encode():
            x ^= c
        if cs[:2].upper() != "%02X" % x:
            continue
        f = body.split(",")
        if f[0][2:] == "DBT" and len(f) > 4 and f[3]:
            out.append(float(f[3]))
        elif f[0][2:] == "DPT" and len(f) > 1 and f[1]:
            out.append(float(f[1]))
    return out


@pytest.mark.parametrize("name", ALT_FILES)
def test_altimeter_dump_matches_independent_decoder(name):
    got = [json.loads(x)["altitude_m"] for x in dump("auv-altimeter", DATA / "altimeter" / name)]
    want = reference_nmea_altitudes((DATA / "altimeter" / name).read_text(errors="replace"))
    assert len(got) == len(want) and len(got) > 0
    assert all(abs(a - b) < 1e-9 for a, b in zip(got, want))
