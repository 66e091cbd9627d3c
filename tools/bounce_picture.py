#!/usr/bin/env python3
"""The README's bounce-light picture: the path-traced truth, sunsky's composite without and
with bounce light, and the error of each against the truth, side by side.

    tools/bounce_picture.py TRUTH.exr WITHOUT.exr WITH.exr OUT.png [--scale 2]

Run with the Mitsuba venv's python (./ci/mitsuba-venv prints it): Mitsuba's Bitmap reads the
OpenEXR files and writes the PNG. One exposure for the three images (the truth's 99.5th
percentile at 90 %), sRGB-encoded; the errors as heat, full red = 2 % of the truth's peak,
the same scale for both."""
import argparse
import numpy as np
import mitsuba as mi

mi.set_variant("scalar_rgb")


def read(path):
    return np.array(mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False))[..., :3]


def srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def heat(e):
    # black -> blue -> red -> yellow, e in [0, 1]
    e = np.clip(e, 0.0, 1.0)[..., None]
    blue, red, yellow = np.array([0.1, 0.2, 1.0]), np.array([1.0, 0.1, 0.05]), np.array([1.0, 1.0, 0.3])
    lo = np.clip(e * 2.0, 0, 1) * np.where(e < 0.5, 1, 0)
    out = np.where(e < 0.5, lo * blue, blue + (red - blue) * np.clip((e - 0.5) * 2.0, 0, 1))
    return np.where(e >= 0.999, yellow, out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("truth")
    ap.add_argument("without")
    ap.add_argument("with_")
    ap.add_argument("out")
    ap.add_argument("--scale", type=int, default=2)
    a = ap.parse_args()
    t, w0, w1 = read(a.truth), read(a.without), read(a.with_)
    if not (t.shape == w0.shape == w1.shape):
        raise SystemExit(f"sizes differ: {t.shape} {w0.shape} {w1.shape}")
    finite = t[np.isfinite(t)]
    k = 0.9 / max(np.percentile(finite, 99.5), 1e-12)
    peak = finite.max()
    err = lambda c: heat(np.abs(c - t).max(axis=2) / (0.02 * peak))
    panels = [srgb(t * k), srgb(w0 * k), srgb(w1 * k), err(w0), err(w1)]
    h, wd = t.shape[:2]
    gap = 4
    sheet = np.full((h, len(panels) * wd + (len(panels) - 1) * gap, 3), 0.125, dtype=np.float32)
    for i, p in enumerate(panels):
        sheet[:, i * (wd + gap): i * (wd + gap) + wd] = p
    sheet = np.repeat(np.repeat(sheet, a.scale, axis=0), a.scale, axis=1)
    mi.Bitmap(np.ascontiguousarray(sheet, dtype=np.float32), mi.Bitmap.PixelFormat.RGB).convert(
        mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, False).write(a.out)
    print(f"wrote {a.out} ({sheet.shape[1]}x{sheet.shape[0]})")


if __name__ == "__main__":
    main()
