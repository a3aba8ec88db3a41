#!/usr/bin/env python3
"""The third renderer, held out: labelled down-camera frames that the detector
has never been tuned on (numpy and OpenCV), with image models of its own.

    bench/vision/render3.py --out DIR [--count N] [--seed S]

Writes DIR/frame_NNNN.jpg and DIR/labels.jsonl in the form of the other two sets
(one line a frame: file, the frame's conditions, and each bin's centre, corners
and whether it is fully in view; here also "lighting", sun or lamp). The camera
geometry, the bins' placement and their labels are render2's (bench/vision/
render2.py): a pinhole is a pinhole. What makes the picture is its own:
- floor: square tiles of 0.1 to 0.35 m (small mosaics to large tiles), grout
  of its own shade (lighter than a dark tile at times), each tile's tint and
  shade, a fine grain over every surface and slow dirt; painted lane stripes;
  bins with rounded corners, a white border above the whitest tiles by as
  little as a few grey levels, and an interior that is dark grey, not black;
- light: either the sun from above (caustics as the focusing of a random
  surface: the Laplacian of a smooth height field; the vehicle's shadow as a
  blurred rectangle) or the vehicle's own lamp beside the camera (a beam whose
  light falls with the angle and the square of the range, and whose
  back-scatter is brightest along its axis; its light crosses the water twice,
  so a frame's turbidity figure stands for the same optical depth either way);
- water: attenuation per channel as pure water's absorption (red most) plus
  the particles' beam attenuation in the cast's proportions, along the light's
  whole path (sun: down from the surface and up to the lens; lamp: out and
  back); forward scatter as a Gaussian whose width grows with the square root
  of each channel's optical depth; back-scatter saturating to a colour that
  the water's own attenuation of the light gives it;
- camera: auto-exposure to a mean grey, the light scale on top, imperfect
  white balance, the sRGB curve, shot and read noise, defocus as a Gaussian,
  motion blur as a line (render2's), JPEG at quality 60 to 95 (4:2:0).
"""
import math
import os
import sys

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)  # loader.py beside this file, also when it is loaded by its path (as the tests load it)
from loader import load  # noqa: E402

render2 = load("render2", os.path.join(HERE, "render2.py"))

W, H, SS = render2.W, render2.H, render2.SS
BIN_L, BIN_W, BIN_B = render2.BIN_L, render2.BIN_W, render2.BIN_B

PALETTES = {  # RGB reflectances, linear
    "white": [(0.84, 0.84, 0.82)],
    "pale_blue": [(0.60, 0.74, 0.86)],
    "cyan": [(0.30, 0.66, 0.74)],
    "grey": [(0.57, 0.58, 0.60)],
    "mixed": [(0.84, 0.84, 0.82), (0.60, 0.74, 0.86), (0.30, 0.66, 0.74), (0.57, 0.58, 0.60),
              (0.16, 0.30, 0.62)],
}
PURE_WATER = np.array([0.35, 0.06, 0.02], np.float32)  # absorption per metre, R G B
WATERS = {  # the particles' beam attenuation per channel, relative to the turbidity figure
    "blue": np.array([0.9, 1.0, 1.1], np.float32),
    "green": np.array([1.0, 0.85, 1.6], np.float32),  # algae: blue taken most
    "neutral": np.array([1.05, 1.0, 0.97], np.float32),  # silt
}


def smooth_noise(shape, cell, rng):
    """A random field of unit spread varying over about cell pixels (bicubic
    from a coarse grid)."""
    h, w = shape
    gh, gw = max(2, int(h / cell) + 3), max(2, int(w / cell) + 3)
    grid = rng.normal(0, 1, (gh, gw)).astype(np.float32)
    big = cv2.resize(grid, (int(gw * cell), int(gh * cell)), interpolation=cv2.INTER_CUBIC)
    return big[:h, :w]


def rounded_rect(px, py, c, yaw, length, width, r):
    """Points of the floor inside a rectangle with corners rounded by r."""
    cs, sn = math.cos(yaw), math.sin(yaw)
    dx, dy = px - c[0], py - c[1]
    u = np.abs(cs * dx + sn * dy) - (length / 2 - r)
    v = np.abs(-sn * dx + cs * dy) - (width / 2 - r)
    return (np.maximum(u, 0) ** 2 + np.maximum(v, 0) ** 2 <= r * r) & (u <= r) & (v <= r)


def floor(px, py, rng, palette, bins, objects):
    """The floor's reflectance (RGB, linear) at world points px, py."""
    tile = rng.uniform(0.10, 0.35)
    grout_w = rng.uniform(0.003, 0.012)
    grout = np.float32(rng.uniform(0.25, 0.55)) * np.array([1.0, 1.0, 0.97], np.float32)
    ox, oy = rng.uniform(0, tile, 2)
    gx, gy = (px - ox) / tile, (py - oy) / tile
    ix, iy = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    salt = int(rng.integers(1 << 30))
    colours = np.array(PALETTES[palette], np.float32)
    pick = (render2.tile_hash(ix, iy, salt) * len(colours)).astype(int) % len(colours)
    shade = (0.95 + 0.10 * render2.tile_hash(ix, iy, salt + 7)).astype(np.float32)
    tint = (render2.tile_hash(ix, iy, salt + 11).astype(np.float32) - 0.5) * 0.04
    refl = colours[pick] * shade[..., None]
    refl[..., 2] += tint
    refl[..., 0] -= tint
    fx, fy = (gx - ix) * tile, (gy - iy) * tile
    refl[(fx < grout_w) | (fy < grout_w)] = grout
    for kind, c, yaw, length, width, colour in objects:
        if kind == "rect":
            refl[render2.in_rect(px, py, c, yaw, length, width)] = colour
        else:  # a disc, length across
            refl[(px - c[0]) ** 2 + (py - c[1]) ** 2 <= (length / 2) ** 2] = colour
    for c, yaw in bins:
        r = rng.uniform(0.0, 0.03)
        # White: brighter than the whitest tiles, if only by a few grey levels.
        white = np.float32(rng.uniform(0.90, 0.96)) * np.array([1.0, 1.0, rng.uniform(0.97, 1.02)], np.float32)
        refl[rounded_rect(px, py, c, yaw, BIN_L, BIN_W, r)] = white
        dark = np.float32(rng.uniform(0.025, 0.08))
        refl[rounded_rect(px, py, c, yaw, BIN_L - 2 * BIN_B, BIN_W - 2 * BIN_B, r)] = (dark, dark, dark * 1.1)
    # The grain of every surface (a couple of centimetres) and slow dirt.
    h, w = px.shape
    grain = 1 + 0.03 * smooth_noise((h, w), 4, rng)
    dirt = 1 + 0.06 * smooth_noise((h, w), 160, rng)
    return np.clip(refl * (grain * dirt)[..., None], 0, 1).astype(np.float32)


def caustics(px, py, rng, strength):
    """The sun's light focused by a wavy surface: where a smooth random height
    field curves up (its Laplacian negative), the light gathers."""
    s = np.zeros_like(px)
    for _ in range(6):
        a, k = rng.uniform(0, 2 * math.pi), rng.uniform(6, 14)
        s += np.cos(k * (px * math.cos(a) + py * math.sin(a)) + rng.uniform(0, 6.3)) * k * k
    s = s / 6 / 100
    return np.maximum(0.2, 1 + strength * np.maximum(0, s) ** 1.5 * 3 - strength * 0.4)


def frame(index, seed, out_dir):
    """Draws frame index of the set seed into out_dir; returns its label line."""
    rng = np.random.default_rng([seed, index, 3])
    alt = rng.uniform(1.0, 3.5)
    cam = render2.Camera(rng.uniform(370, 430), alt, rng.uniform(-math.pi, math.pi),
                         rng.uniform(-0.175, 0.175), rng.uniform(-0.175, 0.175))
    rays = cam.rays(1)
    bins = render2.place_bins(cam, rays, rng, rng.choice([0, 1, 2, 3], p=[0.12, 0.45, 0.3, 0.13]))

    def somewhere():
        d = rays[int(rng.uniform(0.1, 0.9) * H), int(rng.uniform(0.1, 0.9) * W)]
        p = cam.C + d * (-cam.C[2] / d[2])
        return (p[0], p[1])

    # Things that are not bins.
    objects = []
    if rng.uniform() < 0.35:  # a painted lane stripe
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 20.0, rng.uniform(0.2, 0.3),
                        (0.07, 0.09, 0.17)))
    if rng.uniform() < 0.3:  # a path marker
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 1.2, 0.15, (0.85, 0.40, 0.08)))
    if rng.uniform() < 0.25:  # a rope
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 15.0, rng.uniform(0.02, 0.04),
                        (0.15, 0.13, 0.10)))
    if rng.uniform() < 0.25:  # a dark sheet of a bin's interior's size
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), rng.uniform(0.65, 0.85),
                        rng.uniform(0.4, 0.52), (0.05, 0.05, 0.06)))
    if rng.uniform() < 0.2:  # a drain
        objects.append(("disc", somewhere(), 0, 0.3, 0, (0.14, 0.14, 0.15)))
    if rng.uniform() < 0.15:  # a white sheet
        objects.append(("rect", somewhere(), rng.uniform(0, math.pi), 0.8, 0.5, (0.93, 0.93, 0.93)))

    w = rng.uniform()
    turbidity = rng.uniform(0, 0.15) if w < 0.35 else rng.uniform(0.15, 0.5) if w < 0.7 else rng.uniform(0.5, 1.0)
    water = str(rng.choice(list(WATERS)))
    light = rng.uniform(0.45, 1.4)
    palette = str(rng.choice(list(PALETTES)))
    lighting = "lamp" if rng.uniform() < 0.25 else "sun"
    motion = rng.uniform(1, 8) if rng.uniform() < 0.5 else 0.0
    defocus = rng.uniform(0.3, 1.5) if rng.uniform() < 0.4 else 0.0
    quality = int(rng.integers(60, 96))

    d = cam.rays(SS)
    t = -cam.C[2] / np.minimum(d[..., 2], -1e-6)
    refl = floor(cam.C[0] + t * d[..., 0], cam.C[1] + t * d[..., 1], rng, palette, bins, objects)
    refl = cv2.resize(refl, (W, H), interpolation=cv2.INTER_AREA)
    t = -cam.C[2] / np.minimum(rays[..., 2], -1e-6)
    px, py = cam.C[0] + t * rays[..., 0], cam.C[1] + t * rays[..., 1]
    r = (t * np.linalg.norm(rays, axis=-1)).astype(np.float32)  # lens to floor, metres
    cos_floor = (alt / r).astype(np.float32)  # the ray's angle from the vertical
    # Beam attenuation per metre, R G B. turbidity is the particles' share over
    # the lens's own path: the lamp's light crosses the water twice, so its
    # particles are half as thick for the same figure (the envelope's optical
    # depth, up to about 1/m over 3.5 m, holds for both lightings).
    particles = (turbidity if lighting == "sun" else turbidity / 2) * WATERS[water]
    c = particles + PURE_WATER
    if lighting == "sun":
        depth = alt + rng.uniform(0.5, 2.5)  # the floor below the surface
        irr = caustics(px, py, rng, rng.uniform(0, 0.6) * min(1.0, light)) * np.float32(1.0)
        if rng.uniform() < 0.4:  # the vehicle's shadow, the sun a little off the vertical
            a = rng.uniform(0, 2 * math.pi)
            shadow = render2.in_rect(px, py, (0.25 * alt * math.cos(a), 0.25 * alt * math.sin(a)), a, 0.9, 0.4)
            k = int(8 + 10 * alt) | 1
            irr = irr * (1 - rng.uniform(0.3, 0.6) * cv2.GaussianBlur(shadow.astype(np.float32), (k, k), 0))
        down = np.exp(-0.6 * c * depth)  # diffuse, a little less than the beam's
        lit = irr[..., None] * down[None, None, :]
        out_path = r[..., None]
        veil = (1 - np.exp(-c * r[..., None])) * (0.55 + 0.1 * (px / max(1.0, alt))[..., None]) * down
    else:
        spread = math.radians(rng.uniform(35, 60))
        angle = np.arccos(np.clip(cos_floor, -1, 1))
        beam = np.exp(-0.5 * (angle / spread) ** 2)
        lit = (beam * cos_floor / (r * r) * alt * alt)[..., None] * np.ones(3, np.float32)
        out_path = 2 * r[..., None]
        # The lamp stands a little off the lens, which keeps the brightest water
        # just in front of it out of view.
        veil = (1 - np.exp(-2 * c * r[..., None])) * 0.15 * beam[..., None] ** 0.5
    veil = veil * (particles / c)[None, None, :]  # what scatters, not what absorbs
    radiance = refl * lit
    direct = radiance * np.exp(-c * out_path)
    img = direct
    for ch in range(3):  # forward scatter: a Gaussian widening with the optical depth
        tau = float(np.median(particles[ch] * out_path[..., 0]))
        if tau > 0.05:
            sigma = 4 + 14 * math.sqrt(tau)
            scattered = cv2.GaussianBlur(np.ascontiguousarray(radiance[..., ch]), (0, 0), sigma)
            share = np.exp(-PURE_WATER[ch] * out_path[..., 0]) * (1 - np.exp(-0.7 * particles[ch] * out_path[..., 0]))
            img[..., ch] = direct[..., ch] + scattered * share * np.exp(-0.3 * particles[ch] * out_path[..., 0])
    img = (img + veil).astype(np.float32)
    # Marine snow: specks near the lens, lit, some out of focus.
    for _ in range(int(rng.integers(0, 10 + int(120 * turbidity)))):
        x, y, s = rng.uniform(0, W), rng.uniform(0, H), rng.uniform(0.6, 3.0)
        lvl = float(rng.uniform(0.1, 0.5)) / s
        cv2.circle(img, (int(x * 16), int(y * 16)), int(s * 16), (lvl, lvl, lvl), -1, cv2.LINE_AA, 4)
    # Camera: exposure to a mean grey, the light scale on top, white balance off
    # by a few percent a channel, the sRGB curve, blur, noise, JPEG.
    img *= 0.30 / max(1e-4, float(img.mean())) * light
    img *= rng.uniform(0.92, 1.08, 3).astype(np.float32)
    if defocus > 0:
        img = cv2.GaussianBlur(img, (0, 0), defocus)
    img = render2.motion_blur(img, motion, rng)
    img = np.clip(img, 0, 1)
    img = np.where(img <= 0.0031308, 12.92 * img, 1.055 * img ** (1 / 2.4) - 0.055) * 255
    img = img + rng.normal(0, 1, img.shape) * np.sqrt(rng.uniform(0.2, 0.6) * img + rng.uniform(1, 12))
    name = f"frame_{index:04d}.jpg"
    cv2.imwrite(os.path.join(out_dir, name), np.clip(img[..., ::-1], 0, 255).astype(np.uint8),
                [cv2.IMWRITE_JPEG_QUALITY, quality])
    return {"file": name, "altitude": round(alt, 3), "turbidity": round(turbidity, 3),
            "light": round(light, 3), "palette": palette, "cast": water, "lighting": lighting,
            "blur_px": round(max(motion, 2.5 * defocus), 2), "quality": quality,
            "bins": render2.bin_labels(cam, bins)}


if __name__ == "__main__":
    render2.main(frame, 5, __doc__)
