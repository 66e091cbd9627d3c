#!/usr/bin/env python3
"""What the pixel footprint costs the estimate (an experiment, not part of sunsky's pipeline).

    sunsky render scenes/wall_holes.toml --out C1 --width 160 --height 120 --lights 256 --ref-lights 16
    sunsky render scenes/wall_holes.toml --out C4 --width 640 --height 480 --lights 256 --ref-lights 16
    tools/mitsuba_reference.py TWIN --out REF --width 160 --height 120        (see ci/path-traced-references)
    .venv-mitsuba/bin/python tools/footprint_experiment.py C1 C4 REF

Plain least squares of the path-traced photo (direct-only and interreflected) on the model's
columns built three ways: from the 1x digital view (a pixel-centre sample: what sunsky does
today), from the 4x view box-averaged column by column (rho c and rho s max(0, n.l) averaged:
the photo's footprint exactly), and from the 4x view with albedo, c, s and n averaged
separately. Prints the worst relative error over La, Ld and channels for the scene's light and
for frame 200 of the evaluation's day cycle.
"""
import json
import sys

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")


def rd(p):
    a = np.array(mi.Bitmap(p), dtype=np.float64)
    return a[..., 0] if a.ndim == 3 and a.shape[-1] == 1 else a


def load(d):
    return [rd(f"{d}/{n}.exr") for n in ["albedo", "normal", "shadow", "ambient"]], json.load(open(f"{d}/capture.json"))


def main():
    c1, c4, ref = sys.argv[1:4]
    (alb1, n1, s1, amb1), meta = load(c1)
    (alb4, n4, s4, amb4), _ = load(c4)
    h, w = alb1.shape[:2]
    f = alb4.shape[0] // h
    ds = lambda a: a.reshape(h, f, w, f, *a.shape[2:]).mean((1, 3))
    fg4 = (np.abs(n4).sum(-1) > 0).reshape(h, f, w, f).all((1, 3))
    l = np.array(meta["sun_direction"])
    t = meta["truth"]
    cos = lambda n: np.maximum(0, (n * l).sum(-1) / np.maximum(np.linalg.norm(n, axis=-1), 1e-9))
    ways = {
        "pixel centre": (alb1 * amb1[..., None], alb1 * (s1 * cos(n1))[..., None], np.abs(n1).sum(-1) > 0),
        "box, columns": (ds(alb4 * amb4[..., None]), ds(alb4 * (s4 * cos(n4))[..., None]), fg4),
        "box, separate": (ds(alb4) * ds(amb4)[..., None], ds(alb4) * (ds(s4) * cos(ds(n4)))[..., None], fg4),
    }
    for kind in ["direct", "full"]:
        sky, sun = rd(f"{ref}/sky_{kind}.exr"), rd(f"{ref}/sun_{kind}.exr")
        for la, ld, name in [(t["La"], t["Ld"], "scene light"), ([0.729, 0.886, 1.0], [0.859, 0.532, 0.473], "day frame 200")]:
            photo = sky * np.array(la) + sun * np.array(ld)
            out = []
            for label, (a, b, m) in ways.items():
                worst = 0.0
                for k in range(3):
                    mm = m & (a[..., k] > 0.01)
                    x = np.linalg.lstsq(np.stack([a[..., k][mm], b[..., k][mm]], 1) / np.pi, photo[..., k][mm], rcond=None)[0]
                    worst = max(worst, abs(x[0] / la[k] - 1), abs(x[1] / ld[k] - 1))
                out.append(f"{label} {100 * worst:.1f} %")
            print(f"{kind:6} {name:13} " + " | ".join(out))


if __name__ == "__main__":
    main()
