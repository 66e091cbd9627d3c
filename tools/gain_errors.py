#!/usr/bin/env python3
"""The materials' gain errors on the colour worlds of `ci/imperfect-twins OUT` (issue 34).

    tools/gain_errors.py OUT [--sun-visibility rays|shadow-map] [--exact] [SCENE ...]

For each scene, `sunsky estimate scenes/claims/SCENE.toml --photo OUT/SCENE-colours/photo.exr
--calibrate none --material-gains`, then per fitted material and channel |k / (e / s) - 1|:
k the gain fitted, e the true colour error (the colour world's colour over the twin's, from the
two exported twins' twin.json), s the gains' convention (the pixel-weighted mean of e over the
fitted materials, per channel). Prints the median and the worst per scene. With --exact, the
exact twin's photo (OUT/SCENE/photo.exr, whose true gains are all 1): the model's own floor,
what the gains take up of its error against the path tracer.
"""
import argparse
import json
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def colours(path):
    return {m["name"]: m["colour"] for m in json.load(open(path))["meshes"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="ci/imperfect-twins' folder (OUT/<scene> and OUT/<scene>-colours)")
    ap.add_argument("--sun-visibility", default="rays", choices=["rays", "shadow-map"])
    ap.add_argument("--exact", action="store_true", help="the exact twin's photo: every true gain is 1")
    ap.add_argument("scenes", nargs="*", default=["plaza", "steps", "kiosk", "fence"])
    a = ap.parse_args()
    sunsky = os.path.join(ROOT, "target", "release", "sunsky")
    for sc in a.scenes:
        twin = colours(os.path.join(a.out, sc, "twin", "twin.json"))
        world_dir = sc if a.exact else f"{sc}-colours"
        world = colours(os.path.join(a.out, world_dir, "twin", "twin.json"))
        run = subprocess.run(
            [sunsky, "estimate", os.path.join(ROOT, "scenes", "claims", f"{sc}.toml"), "--photo",
             os.path.join(a.out, world_dir, "photo.exr"), "--calibrate", "none", "--material-gains",
             "--sun-visibility", a.sun_visibility, "--json", "--quiet"],
            capture_output=True, text=True)
        if not run.stdout.strip():
            raise SystemExit(f"{sc}: sunsky estimate failed: {run.stderr.strip()}")
        j = json.loads(run.stdout)
        errs = []
        for ch in range(3):
            fit = [m for m in j["materials"]["materials"] if m["fitted"][ch]]
            if not fit:
                continue
            e = {m["name"]: world[m["name"]][ch] / twin[m["name"]][ch] for m in fit}
            s = sum(e[m["name"]] * m["pixels"][ch] for m in fit) / sum(m["pixels"][ch] for m in fit)
            errs += [(abs(m["gain"][ch] / (e[m["name"]] / s) - 1), m["name"], "rgb"[ch]) for m in fit]
        if not errs:
            print(f"{sc}: no gain fitted; status {j['status']}")
            continue
        errs.sort()
        worst = errs[-1]
        print(f"{sc}: {len(errs)} gains, median {100 * errs[len(errs) // 2][0]:.1f} %, "
              f"worst {100 * worst[0]:.1f} % ({worst[1]}, {worst[2]}); status {j['status']}")


if __name__ == "__main__":
    main()
