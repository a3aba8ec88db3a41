#!/usr/bin/env python3
"""What a labelled set's frames contain: the bins' border against the floor.

    bench/vision/contrast.py SET_DIR... [--build build]

For each bin fully in view, from its labelled outer corners on the frame's grey
image (full resolution, no detector involved): the mean grey of the interior's
middle, of the border's band (the ring between 0.84 and 0.95 of the outer
rectangle, inside the white band on all four sides) and of the floor beyond
(the ring between 1.08 and 1.25), and the pixel noise (the interior's residual
after a 5x5 median). Each mean is over hundreds to thousands of pixels, so a
step under 2 grey levels is not the noise hiding a border: the border does not
stand above the floor (its light may still be in the frame, spread into the
interior's blurred edge by the water's forward scatter: bench/vision/twins.py
measures that). Printed per condition (the benchmark's buckets): how many bins,
the median border-interior and border-floor steps, the share whose border is
under 2 and under 5 grey levels above the floor, and, with --build, the share
the project's detector finds (auv-vision bins, its defaults) and the median
border-floor step of the bins it misses.
"""
import argparse
import json
import math
import os
import subprocess
import sys

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)  # loader.py beside this file, also when it is loaded by its path (as the tests load twins.py)
from loader import load  # noqa: E402

bench = load("vision_bench", os.path.join(HERE, "run"))


def ring(shape, corners, centre, inner, outer):
    def mask(f):
        m = np.zeros(shape, np.uint8)
        pts = [[centre[0] + f * (p[0] - centre[0]), centre[1] + f * (p[1] - centre[1])] for p in corners]
        cv2.fillConvexPoly(m, np.round(np.array(pts) * 16).astype(np.int32), 1, cv2.LINE_8, 4)
        return m.astype(bool)
    return mask(outer) & ~mask(inner) if inner > 0 else mask(outer)


def measure(set_dir):
    rows = []
    for line in open(os.path.join(set_dir, "labels.jsonl")):
        frame = json.loads(line)
        bins = [b for b in frame["bins"] if b["full"]]
        if not bins:
            continue
        grey = cv2.imread(os.path.join(set_dir, frame["file"]), cv2.IMREAD_GRAYSCALE)
        residual = grey.astype(np.float32) - cv2.medianBlur(grey, 5).astype(np.float32)
        grey = grey.astype(np.float32)
        for b in bins:
            c, centre = b["corners_px"], b["center_px"]
            interior = ring(grey.shape, c, centre, 0, 0.6 * 0.45 / 0.61)
            band = ring(grey.shape, c, centre, 0.84, 0.95)
            floor = ring(grey.shape, c, centre, 1.08, 1.25)
            if min(interior.sum(), band.sum(), floor.sum()) < 20:
                continue
            rows.append({"frame": frame, "centre": centre, "interior": float(grey[interior].mean()),
                         "border": float(grey[band].mean()), "floor": float(grey[floor].mean()),
                         "noise": float(residual[interior].std())})
    return rows


def found_by_detector(build, set_dir, rows):
    files = sorted({os.path.join(set_dir, r["frame"]["file"]) for r in rows})
    out = subprocess.run([os.path.join(build, "bin", "auv-vision"), "bins"] + files, check=True,
                         capture_output=True, text=True).stdout
    bins = {os.path.basename(json.loads(l)["file"]): json.loads(l)["bins"] for l in out.splitlines()}
    for r in rows:
        r["found"] = any(math.hypot(d["center_px"][0] - r["centre"][0], d["center_px"][1] - r["centre"][1]) < 15
                         for d in bins[r["frame"]["file"]])


def median(values):
    values = sorted(values)
    return values[len(values) // 2] if values else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sets", nargs="+")
    ap.add_argument("--build", help="also run the detector (BUILD/bin/auv-vision) and split found and missed")
    args = ap.parse_args()
    for set_dir in args.sets:
        rows = measure(set_dir)
        if args.build:
            found_by_detector(os.path.abspath(args.build), set_dir, rows)
        print(f"\n== {set_dir}: {len(rows)} bins fully in view")
        print(f"{'condition':<26} {'bins':>5} {'border-int':>10} {'border-floor':>12} {'<2 levels':>9} "
              f"{'<5 levels':>9} {'noise':>5}" + (f" {'found':>6} {'missed: b-f':>11}" if args.build else ""))
        buckets = [(f"{cond}: {name}", lambda r, f=field, t=test: t(r["frame"][f]))
                   for cond, field, tests in bench.CONDITIONS for name, test in tests]
        for label, test in buckets + [("overall", lambda r: True)]:
            s = [r for r in rows if test(r)]
            if not s:
                continue
            step = [r["border"] - r["floor"] for r in s]
            line = (f"{label:<26} {len(s):>5} {median([r['border'] - r['interior'] for r in s]):>10.1f} "
                    f"{median(step):>12.1f} {sum(v < 2 for v in step) / len(s):>9.2f} "
                    f"{sum(v < 5 for v in step) / len(s):>9.2f} {median([r['noise'] for r in s]):>5.1f}")
            if args.build:
                missed = [r["border"] - r["floor"] for r in s if not r["found"]]
                line += f" {sum(r['found'] for r in s) / len(s):>6.3f} {median(missed):>11.1f}"
            print(line)


if __name__ == "__main__":
    main()
