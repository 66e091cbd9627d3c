#!/usr/bin/env python3
"""The README's calibration picture: a phone-like photo (a path-traced photo through a filmic
tone curve, 8 bits), sunsky's composite read through the sRGB curve (no calibration), the
composite with the camera's response fitted (`--response auto`), and the path-traced truth
(the object really there, through the same curve), side by side, each in the photo's tone.

    tools/calibration_picture.py PHOTO.png WITHOUT.png WITH.png TRUTH.png OUT.png [--scale 2]

The inputs are 8-bit PNGs: the photo and the truth as tone-mapped, the two composites as
`insert --photo` writes composite.png (already in the photo's tone). Run with the Mitsuba
venv's python (./ci/mitsuba-venv prints it): Mitsuba's Bitmap reads and writes the PNGs."""
import argparse
import numpy as np
import mitsuba as mi

mi.set_variant("scalar_rgb")


def read(path):
    return np.array(mi.Bitmap(path))[..., :3].astype(np.uint8)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for name in ("photo", "without", "with_", "truth", "out"):
        ap.add_argument(name)
    ap.add_argument("--scale", type=int, default=2)
    a = ap.parse_args()
    panels = [read(p) for p in (a.photo, a.without, a.with_, a.truth)]
    if len({p.shape for p in panels}) != 1:
        raise SystemExit("the four images must be the same size: " + ", ".join(str(p.shape) for p in panels))
    gap = np.full((panels[0].shape[0], 4, 3), 255, np.uint8)
    row = np.concatenate([x for p in panels for x in (p, gap)][:-1], axis=1)
    row = row.repeat(a.scale, axis=0).repeat(a.scale, axis=1)
    mi.Bitmap(row).write(a.out)


if __name__ == "__main__":
    main()
