#!/usr/bin/env python3
"""The second renderer: labelled down-camera frames of bins on a tiled floor,
written apart from lib/scene (numpy and OpenCV), with its own camera, floor,
water and light models, so that the detector is never judged on one renderer.

    bench/vision/render2.py --out DIR [--count N] [--seed S]

Writes DIR/frame_NNNN.jpg and DIR/labels.jsonl in auv-vision-gen's form (one
line a frame: file, the frame's conditions, and each bin's centre, corners and
whether it is fully in view).

How it differs from lib/scene (which warps a floor texture through a
homography and adds effects on a coarse grid):
- the floor is evaluated per pixel, procedurally, at twice the resolution and
  averaged down (anti-aliasing by supersampling): tiles, grout, bins and the
  other objects are functions of the world point each pixel's ray meets;
- light: sunlight through a wavy surface, as caustics from a sum of travelling
  waves on the floor raised to a power, a brightness field of a few random
  low-frequency waves across the floor, the vehicle's shadow cast along the
  sun's direction, and each bin's own shadow (a dark offset rim);
- water: per-channel attenuation of a chosen cast (Beer-Lambert along the
  floor-to-camera path and the surface-to-floor path), back-scatter that
  saturates to the cast's colour with range, forward scattering as the floor
  image box-blurred in proportion to the optical depth, and marine snow;
- camera: auto-exposure towards a mean grey (the light scale multiplies it:
  dim light is a darker frame), gamma, shot and read noise, defocus as a disc,
  motion blur as a line, JPEG at quality 60 to 95.
"""
import argparse
import json
import math
import os

import cv2
import numpy as np

W, H = 640, 480
SS = 2  # supersampling
BIN_L, BIN_W, BIN_B = 0.91, 0.61, 0.08

PALETTES = {  # RGB, linear 0..1
    "white": [(0.86, 0.87, 0.88)],
    "pale_blue": [(0.70, 0.80, 0.88)],
    "cyan": [(0.42, 0.75, 0.80)],
    "grey": [(0.64, 0.65, 0.66)],
    "mixed": [(0.86, 0.87, 0.88), (0.70, 0.80, 0.88), (0.42, 0.75, 0.80), (0.64, 0.65, 0.66),
              (0.30, 0.45, 0.75)],
}
CASTS = {  # attenuation per channel (R, G, B) relative to the beam attenuation, and the back-scatter colour
    "blue": ((1.6, 0.8, 0.6), (0.15, 0.45, 0.65)),
    "green": ((1.4, 0.6, 1.0), (0.20, 0.55, 0.35)),
    "neutral": ((1.1, 0.95, 0.95), (0.40, 0.50, 0.55)),
}


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


class Camera:
    """A pinhole above the floor plane z = 0 at height alt, looking down: camera x
    is the world's x turned by the heading, camera y its -y, the optical axis -z;
    then tipped by tilt_x, tilt_y about the camera's own axes."""

    def __init__(self, f, alt, heading, tilt_x, tilt_y, x=0.0, y=0.0):
        self.f, self.cx, self.cy = f, (W - 1) / 2, (H - 1) / 2
        self.C = np.array([x, y, alt])
        down = np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1.0]])
        self.R = rot_z(heading) @ down @ rot_x(tilt_x) @ rot_y(tilt_y)  # camera -> world

    def rays(self, ss):
        u = (np.arange(W * ss) + 0.5) / ss - 0.5
        v = (np.arange(H * ss) + 0.5) / ss - 0.5
        uu, vv = np.meshgrid(u, v)
        d = np.stack([(uu - self.cx) / self.f, (vv - self.cy) / self.f, np.ones_like(uu)], -1)
        return (d @ self.R.T).astype(np.float32)

    def project(self, p):
        q = self.R.T @ (np.asarray(p, float) - self.C)
        if q[2] <= 1e-6:
            return None
        return [self.f * q[0] / q[2] + self.cx, self.f * q[1] / q[2] + self.cy]


def rect_corners(c, yaw, length, width):
    cs, sn = math.cos(yaw), math.sin(yaw)
    out = []
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        x, y = sx * length / 2, sy * width / 2
        out.append((c[0] + cs * x - sn * y, c[1] + sn * x + cs * y, 0.0))
    return out


def in_rect(px, py, c, yaw, length, width):
    cs, sn = math.cos(yaw), math.sin(yaw)
    dx, dy = px - c[0], py - c[1]
    u = cs * dx + sn * dy
    v = -sn * dx + cs * dy
    return (np.abs(u) <= length / 2) & (np.abs(v) <= width / 2)


def tile_hash(ix, iy, salt):
    h = (ix * 73856093) ^ (iy * 19349663) ^ salt
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFF) / 65535.0


def place_bins(cam, rays, rng, want):
    """Up to want bins ((centre, yaw) on the floor, 1.2 m apart at least) under cam
    (rays: its rays a pixel apart): most well inside the view, the rest around its
    edges."""
    bins = []
    for _ in range(200):
        if len(bins) >= want:
            break
        inside = rng.uniform() < 0.7
        lo, hi = (0.2, 0.8) if inside else (-0.1, 1.1)
        u, v = int(np.clip(rng.uniform(lo, hi) * W, 0, W - 1)), int(np.clip(rng.uniform(lo, hi) * H, 0, H - 1))
        d = rays[v, u]
        if d[2] >= -1e-6:
            continue
        p = cam.C + d * (-cam.C[2] / d[2]) + np.append(rng.uniform(-0.05, 0.05, 2), 0)
        if all(math.hypot(p[0] - b[0][0], p[1] - b[0][1]) > 1.2 for b in bins):
            bins.append(((p[0], p[1]), rng.uniform(0, math.pi)))
    return bins


def bin_labels(cam, bins):
    """The labels of the bins ((centre, yaw) on the floor) that cam sees: each one's
    centre, corners (the whole bin, border included) and angle in pixels, and whether
    it is fully in view; a bin wholly out of view has none."""
    labels = []
    for c, yaw in bins:
        corners = [cam.project(p) for p in rect_corners(c, yaw, BIN_L, BIN_W)]
        centre = cam.project((c[0], c[1], 0.0))
        if any(p is None for p in corners) or centre is None:
            continue
        full = all(0 <= p[0] <= W - 1 and 0 <= p[1] <= H - 1 for p in corners)
        quad = np.array(corners, np.float32)
        frame_poly = np.array([[0, 0], [W - 1, 0], [W - 1, H - 1], [0, H - 1]], np.float32)
        if cv2.contourArea(quad, True) < 0:
            quad = quad[::-1].copy()
        area, _ = cv2.intersectConvexConvex(quad, frame_poly)
        if not full and area <= 1.0:
            continue
        labels.append({"center_px": [round(centre[0], 2), round(centre[1], 2)],
                       "corners_px": [[round(p[0], 2), round(p[1], 2)] for p in corners],
                       "angle_deg": round(math.degrees(math.atan2(corners[0][1] - corners[1][1],
                                                                  corners[0][0] - corners[1][0])), 2),
                       "full": bool(full)})
    return labels


def motion_blur(img, length, rng):
    """img smeared along a line length pixels long in a random direction (drawn from
    rng only when length is over a pixel); img itself when it is not."""
    if length <= 1:
        return img
    n = int(math.ceil(length)) | 1
    kern = np.zeros((n, n), np.float32)
    a = rng.uniform(0, math.pi)
    m = (n - 1) / 2
    cv2.line(kern, (int(round((m - math.cos(a) * length / 2) * 16)), int(round((m - math.sin(a) * length / 2) * 16))),
             (int(round((m + math.cos(a) * length / 2) * 16)), int(round((m + math.sin(a) * length / 2) * 16))),
             1.0, 1, cv2.LINE_AA, 4)
    return cv2.filter2D(img, -1, kern / kern.sum())


def floor_colour(px, py, rng, palette, tile, grout, bins, objects, sun, time, borders=True):
    """Reflectance (RGB, 0..1) of the floor at world points px, py. With borders False the
    bins are drawn without their white border (the floor shows there, unshadowed; the
    shadow's rim beyond the bin stays): the borderless twin of bench/vision/twins.py."""
    ox, oy = rng.uniform(0, tile, 2)
    gx, gy = (px - ox) / tile, (py - oy) / tile
    ix, iy = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    salt = int(rng.integers(1 << 30))
    colours = np.array(PALETTES[palette], np.float32)
    pick = (tile_hash(ix, iy, salt) * len(colours)).astype(int) % len(colours)
    shade = (0.94 + 0.12 * tile_hash(ix, iy, salt + 1)).astype(np.float32)
    refl = colours[pick] * shade[..., None]
    fx, fy = (gx - ix) * tile, (gy - iy) * tile
    on_grout = (fx < grout) | (fy < grout)
    refl[on_grout] = (0.28, 0.29, 0.27)
    for kind, c, yaw, length, width, colour in objects:
        if kind == "rect":
            refl[in_rect(px, py, c, yaw, length, width)] = colour
        elif kind == "disc":
            refl[(px - c[0]) ** 2 + (py - c[1]) ** 2 <= (length / 2) ** 2] = colour
    unshadowed = None if borders else refl.copy()
    # Each bin's shadow on the floor: its outline offset away from the sun.
    for c, yaw in bins:
        sc = (c[0] + 0.04 * math.cos(sun), c[1] + 0.04 * math.sin(sun))
        refl[in_rect(px, py, sc, yaw, BIN_L, BIN_W)] *= 0.75
    for c, yaw in bins:
        outline = in_rect(px, py, c, yaw, BIN_L, BIN_W)
        if borders:
            refl[outline] = (0.92, 0.92, 0.91)
        else:  # the floor as it is beside the bin, not the shadow the border stood on
            refl[outline] = unshadowed[outline]
        refl[in_rect(px, py, c, yaw, BIN_L - 2 * BIN_B, BIN_W - 2 * BIN_B)] = (0.035, 0.035, 0.04)
    return refl


def caustics(px, py, rng, strength, time):
    """Sunlight focused by surface waves: a sum of travelling waves on the floor,
    its crests sharpened by a power."""
    s = np.zeros_like(px)
    for _ in range(5):
        a = rng.uniform(0, 2 * math.pi)
        k = rng.uniform(5, 11)  # rad/m
        s += np.cos(k * (px * math.cos(a) + py * math.sin(a)) + rng.uniform(0, 6.3) + 1.3 * time)
    s = (s / 5 + 1) / 2  # 0..1
    return 1 - strength * 0.5 + strength * 2.5 * s ** 6


def frame(index, seed, out_dir, borders=True, noise=True):
    """Draws frame index of the set seed into out_dir and returns its label line. With
    out_dir None nothing is written and (label line, the image before noise (H x W x 3 RGB,
    0..255, float), the noise's variance at each pixel and channel) is returned; with
    borders False the bins have no white border; with noise False the image keeps none
    (the random draws are the same either way, so the frame is otherwise the same)."""
    rng = np.random.default_rng([seed, index])
    alt = rng.uniform(1.0, 3.5)
    f = rng.uniform(360, 440)
    cam = Camera(f, alt, rng.uniform(-math.pi, math.pi), rng.uniform(-0.175, 0.175),
                 rng.uniform(-0.175, 0.175))

    # Bins: 0 to 3, most well inside the view, the rest around its edges.
    want = rng.choice([0, 1, 2, 3], p=[0.15, 0.45, 0.28, 0.12])
    rays = cam.rays(1)
    bins = place_bins(cam, rays, rng, want)

    # Things that are not bins: path markers, lane ropes, drains, dark and white sheets.
    objects = []

    def somewhere():
        u, v = int(rng.uniform(0.1, 0.9) * W), int(rng.uniform(0.1, 0.9) * H)
        d = rays[v, u]
        p = cam.C + d * (-cam.C[2] / d[2])
        return (p[0], p[1])

    if rng.uniform() < 0.3:
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 1.2, 0.15, (0.9, 0.45, 0.1)))
    if rng.uniform() < 0.3:
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 12.0, rng.uniform(0.03, 0.06),
                        (0.2, 0.15, 0.1)))
    if rng.uniform() < 0.2:
        objects.append(("disc", somewhere(), 0, 0.35, 0, (0.12, 0.12, 0.12)))
    if rng.uniform() < 0.2:
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 0.75, 0.45, (0.06, 0.06, 0.07)))
    if rng.uniform() < 0.15:
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 0.8, 0.5, (0.93, 0.93, 0.92)))

    # Conditions.
    w = rng.uniform()
    turbidity = rng.uniform(0, 0.15) if w < 0.35 else rng.uniform(0.15, 0.5) if w < 0.7 else rng.uniform(0.5, 1.0)
    cast = rng.choice(list(CASTS))
    light = rng.uniform(0.45, 1.4)
    palette = rng.choice(list(PALETTES))
    motion = rng.uniform(1, 8) if rng.uniform() < 0.5 else 0.0
    defocus = rng.uniform(0, 2.5) if rng.uniform() < 0.5 else 0.0
    sun = rng.uniform(0, 2 * math.pi)
    time = rng.uniform(0, 100)
    caustic = rng.uniform(0, 0.3 + 0.5 * max(0, light - 0.8))
    quality = int(rng.integers(60, 96))

    # The floor's reflectance at each supersampled pixel, averaged down
    # (anti-aliased edges); light and water vary slowly: at the frame's pixels.
    d = cam.rays(SS)
    t = -cam.C[2] / np.minimum(d[..., 2], -1e-6)
    refl = floor_colour(cam.C[0] + t * d[..., 0], cam.C[1] + t * d[..., 1], rng, palette,
                        rng.uniform(0.2, 0.32), rng.uniform(0.006, 0.014), bins, objects, sun, time, borders)
    refl = cv2.resize(refl.astype(np.float32), (W, H), interpolation=cv2.INTER_AREA)
    d = rays
    t = -cam.C[2] / np.minimum(d[..., 2], -1e-6)
    px, py = cam.C[0] + t * d[..., 0], cam.C[1] + t * d[..., 1]
    path = (t * np.linalg.norm(d, axis=-1)).astype(np.float32)  # metres of water from floor to lens
    # Sunlight: caustics, a slow brightness field, the vehicle's shadow.
    lit = caustics(px, py, rng, caustic, time)
    for _ in range(3):
        a, k = rng.uniform(0, 2 * math.pi), rng.uniform(0.3, 1.2)
        lit *= 1 + rng.uniform(0, 0.2) * np.cos(k * (px * math.cos(a) + py * math.sin(a)) + rng.uniform(0, 6.3))
    if rng.uniform() < 0.4:
        sx = cam.C[0] + 0.3 * alt * math.cos(sun)
        sy = cam.C[1] + 0.3 * alt * math.sin(sun)
        r2 = ((px - sx) / 0.5) ** 2 + ((py - sy) / 0.25) ** 2
        lit *= 1 - rng.uniform(0.2, 0.5) * np.exp(-r2)
    lit = lit.astype(np.float32)
    # Water: the beam attenuation per channel along the floor-to-lens path,
    # (and the light's own way down, a dimming); forward scatter blurred with
    # the optical depth; back-scatter rising to the cast's colour.
    ratio, colour = CASTS[cast]
    ratio, colour = np.array(ratio, np.float32), np.array(colour, np.float32)
    c = np.float32(turbidity + 0.04)  # pure water's own
    depth_down = 4.0 - alt
    direct = np.exp(-(c * ratio)[None, None, :] * path[..., None])
    radiance = refl * lit[..., None] * np.exp(-c * ratio * depth_down * 0.3)
    img = radiance * direct
    if turbidity > 0.05:
        tau = float(turbidity * np.median(path))
        k = max(3, int(2 + 8 * tau) | 1)
        scattered = cv2.blur(radiance, (k, k))
        fwd = np.exp(-(0.25 * c * ratio)[None, None, :] * path[..., None]) - direct
        img = img + scattered * np.maximum(fwd, 0)
    back = colour[None, None, :] * 0.8 * (1 - np.exp(-c * path[..., None]))
    img = (img + back).astype(np.float32)
    # Marine snow: small bright particles out of focus.
    for _ in range(int(rng.uniform(0, 1) < 0.4) * int(rng.integers(5, 20 + int(80 * turbidity)))):
        cx, cy = rng.uniform(0, W), rng.uniform(0, H)
        cv2.circle(img, (int(cx * 16), int(cy * 16)), int(rng.uniform(0.5, 2) * 16),
                   tuple(float(v) for v in colour * rng.uniform(0.6, 1.2) + 0.2), -1, cv2.LINE_AA, 4)
    # Camera: exposure set on the mean, the light scale on top; vignetting; gamma.
    yy, xx = np.mgrid[0:H, 0:W]
    r2 = ((xx - W / 2) ** 2 + (yy - H / 2) ** 2) / ((W / 2) ** 2 + (H / 2) ** 2)
    img *= (1 - rng.uniform(0, 0.4) * r2)[..., None]
    img *= 0.42 / max(1e-3, float(img.mean())) * light
    if defocus > 0.3:
        r = max(1, int(round(defocus)))
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)).astype(np.float32)
        img = cv2.filter2D(img, -1, disc / disc.sum())
    img = motion_blur(img, motion, rng)
    img = np.clip(img, 0, 1) ** (1 / 2.2) * 255
    clean = img
    gauss = rng.normal(0, 1, img.shape)
    variance = 0.3 * img + rng.uniform(1, 16)  # shot and read noise
    if noise:
        img = img + gauss * np.sqrt(variance)
    bgr = np.clip(img[..., ::-1], 0, 255).astype(np.uint8)
    name = f"frame_{index:04d}.jpg"
    if out_dir is not None:
        cv2.imwrite(os.path.join(out_dir, name), bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])

    labels = bin_labels(cam, bins)
    line = {"file": name, "altitude": round(alt, 3), "turbidity": round(turbidity, 3),
            "light": round(light, 3), "palette": str(palette), "cast": str(cast),
            "blur_px": round(max(motion, 2 * defocus), 2), "quality": quality, "bins": labels}
    return line if out_dir is not None else (line, clean, variance)


def main(draw=frame, default_seed=11, doc=__doc__):
    """The command line of a renderer whose draw(index, seed, out_dir) writes a frame
    and returns its label line (render2's, and render3's)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--count", type=int, default=600)
    ap.add_argument("--seed", type=int, default=default_seed)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    cv2.setNumThreads(1)
    with open(os.path.join(args.out, "labels.jsonl"), "w") as f:
        for i in range(args.count):
            f.write(json.dumps(draw(i, args.seed, args.out)) + "\n")


if __name__ == "__main__":
    main()
