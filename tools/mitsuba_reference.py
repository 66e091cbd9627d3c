#!/usr/bin/env python3
"""Path-traced reference photos of a sunsky digital twin, rendered by Mitsuba 3 (variant scalar_rgb).

    sunsky twin SCENE.toml --out TWIN            # the scene as sunsky sees it
    tools/mitsuba_reference.py TWIN --out REF [--width 320 --height 240 --spp 64]

Light transport is linear in the emitters, so the tool renders each emitter alone at unit
strength and the photo of any (La, Ld) is, per RGB channel, La * sky + Ld * sun:

    sky_{direct,full}[_object].exr   the sky alone, La = 1 (radiance 1/pi over the upper hemisphere)
    sun_{direct,full}[_object].exr   the sun alone, Ld = 1 (irradiance at normal incidence)
    photo[_direct][_object].exr      the twin's own La and Ld combined: what a camera would see
    reference.json                   sizes, samples, depths, versions, seconds per render

`full` is path tracing with interreflections (max_depth 6 by default: up to 5 bounces after the
first hit); `direct` is max_depth 2 (emitter -> surface -> camera). `_object` renders include
the twin's inserted object. The sampler is `ldsampler` with one seed: its samples depend only on
the pixel and the sample index, so a render with the object minus one without it is clean
wherever the object changes nothing. The film's reconstruction filter is a box over the pixel
(a camera pixel's footprint), not Mitsuba's default Gaussian.

Conventions, checked by tests/photo.rs against sunsky's own camera view:
- camera: `perspective`, `fov_axis` y, `look_at` from the twin's camera;
- sun: `directional` whose `direction` is where the light travels, i.e. minus the direction
  towards the sun; its `irradiance` is Ld;
- sky: `envmap` from a latitude-longitude bitmap whose upper half (rows above the equator) is
  1/pi and lower half 0; Mitsuba's envmap pole is its local +Y, the twin's up (+Y);
- clear sky (`--sky hosek-wilkie:T`): Mitsuba's `sunsky` emitter with its solar disc off
  (`sun_scale` 0; the sun stays the `directional` above), turbidity T, ground albedo 0.3. Its
  local frame is +Z up: `to_world` maps local (x, y, z) to world (x, z, -y); its `sun_direction`
  is taken in world space (Mitsuba maps it into the local frame itself: a local direction
  there puts the bright side opposite the sun, which the check below caught). Its radiance is scaled per channel so that an unoccluded
  horizontal surface gets irradiance 1 (unit La, as the uniform sky): the scale comes from a
  white-plane render (a white diffuse plane under the sky alone reflects E/pi) and is checked
  against the emitter's radiance integrated over the hemisphere, and the sky is checked to be
  brighter towards the sun than away from it (the rotation); reference.json records all three;
- materials: `twosided` `diffuse` (sunsky lights the side the camera sees), reflectance the
  twin's linear colour or its linear EXR texture (`raw`, bilinear, repeat; sunsky's sampler is
  bilinear without mipmaps, repeat).
"""

import argparse
import json
import math
import os
import sys
import time

FORMAT = "sunsky-pathtraced/1"


def fail(msg):
    print(f"mitsuba_reference: {msg}", file=sys.stderr)
    sys.exit(1)


def load_twin(twin_dir):
    path = os.path.join(twin_dir, "twin.json")
    try:
        with open(path) as f:
            twin = json.load(f)
    except (OSError, ValueError) as e:
        fail(f"{path}: {e}")
    if twin.get("format") != "sunsky-twin/1":
        fail(f"{path}: format {twin.get('format')!r} is not sunsky-twin/1 (write it with `sunsky twin`)")
    return twin


def scene_dict(mi, twin, twin_dir, args, emitter, with_object):
    T = mi.ScalarTransform4f
    cam = twin["camera"]
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": args.depth, "hide_emitters": False},
        "sensor": {
            "type": "perspective",
            "fov": cam["fov_y_deg"],
            "fov_axis": "y",
            "near_clip": 0.01,
            "far_clip": 10000.0,
            "to_world": T().look_at(origin=cam["position"], target=cam["look_at"], up=cam["up"]),
            "sampler": {"type": "ldsampler", "sample_count": args.spp, "seed": args.seed},
            "film": {
                "type": "hdrfilm",
                "width": args.width,
                "height": args.height,
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
                "component_format": "float32",
            },
        },
    }
    if emitter == "sun":
        l = twin["sun_direction"]
        d["sun"] = {
            "type": "directional",
            "direction": [-l[0], -l[1], -l[2]],
            "irradiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]},
        }
    elif args.sky != "uniform":
        d["sky"] = clear_sky(mi, twin, args.sky_turbidity, args.sky_scale)
    else:
        import numpy as np

        h = args.envmap_height
        env = np.zeros((h, 2 * h, 3), dtype=np.float32)
        env[: h // 2] = 1.0 / math.pi  # upper hemisphere: unit La
        d["sky"] = {"type": "envmap", "bitmap": mi.Bitmap(env)}
    for i, m in enumerate(twin["meshes"]):
        if m.get("object") and not with_object:
            continue
        if m.get("texture"):
            refl = {
                "type": "bitmap",
                "filename": os.path.join(twin_dir, m["texture"]),
                "raw": True,
                "filter_type": "bilinear",
                "wrap_mode": "repeat",
            }
        else:
            refl = {"type": "rgb", "value": m["colour"]}
        d[f"mesh_{i}"] = {
            "type": "ply",
            "filename": os.path.join(twin_dir, m["ply"]),
            "face_normals": False,
            "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": refl}},
        }
    return d


def clear_sky(mi, twin, turbidity, scale=(1.0, 1.0, 1.0)):
    """The `sunsky` emitter's sky (no solar disc), rotated from its +Z up to the twin's +Y, times
    `scale` per channel (an RGB `sky_scale` is not a parameter: a scalar 1 here, the per-channel
    scale applied to the renders)."""
    l = twin["sun_direction"]
    m = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    return {
        "type": "sunsky",
        "sun_direction": [l[0], l[1], l[2]],
        "turbidity": turbidity,
        "albedo": 0.3,
        "sun_scale": 0.0,
        "sky_scale": 1.0,
        "to_world": mi.ScalarTransform4f(m),
    }


def sky_calibration(mi, twin, turbidity, spp):
    """Per channel, the clear sky's irradiance on an unoccluded horizontal surface two ways: a
    white diffuse plane (reflectance 1, radiance E/pi) seen from above, and the emitter's
    radiance integrated over the upper hemisphere; what arrives from below the horizon over
    that (0 when its up is +Y); and its radiance towards the sun over that at the mirrored
    azimuth (> 1 when the sun is where the twin has it)."""
    import numpy as np
    import drjit as dr

    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "sensor": {
            "type": "perspective",
            "fov": 10.0,
            "to_world": T().look_at(origin=[0, 1, 0], target=[0, 0, 0], up=[0, 0, 1]),
            "sampler": {"type": "ldsampler", "sample_count": spp},
            "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        },
        "sky": clear_sky(mi, twin, turbidity),
        "plane": {
            "type": "rectangle",
            "to_world": T().rotate([1, 0, 0], -90).scale(1.0e4),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}},
        },
    })
    img = np.array(mi.render(scene, spp=spp), dtype=np.float64)
    plane = (img.reshape(-1, 3).mean(axis=0) * math.pi).tolist()
    emitter = scene.emitters()[0]

    def radiance(d):
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(-d[0], -d[1], -d[2])
        v = emitter.eval(si)
        return np.array([v[0], v[1], v[2]], dtype=np.float64)

    n = 20000
    e = np.zeros(3)
    below = np.zeros(3)
    golden = math.pi * (3.0 - math.sqrt(5.0))
    for i in range(n):
        z = 1.0 - (i + 0.5) / n
        r = math.sqrt(max(0.0, 1.0 - z * z))
        phi = i * golden
        e += radiance((r * math.cos(phi), z, r * math.sin(phi))) * z
        below += radiance((r * math.cos(phi), -z, r * math.sin(phi))) * z
    integrated = (e * 2.0 * math.pi / n).tolist()
    l = twin["sun_direction"]
    towards = radiance((l[0], max(l[1], 0.05), l[2]))
    away = radiance((-l[0], max(l[1], 0.05), -l[2]))
    return {
        "white_plane": plane,
        "integrated": integrated,
        "sun_over_away": float(towards.sum() / max(away.sum(), 1e-30)),
        "below_over_above": float(below.sum() / max(e.sum(), 1e-30)),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("twin", help="folder written by `sunsky twin`")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=64, help="samples per pixel (a power of two)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-depth", type=int, default=6, help="path length of the full render (>= 3)")
    ap.add_argument("--envmap-height", type=int, default=512)
    ap.add_argument("--no-object", action="store_true", help="skip the renders with the object")
    ap.add_argument("--direct-only", action="store_true", help="skip the interreflected renders")
    ap.add_argument("--full-only", action="store_true", help="skip the direct-only renders")
    ap.add_argument("--sky", default="uniform",
                    help="uniform (default) or hosek-wilkie:T, Mitsuba's sunsky sky at turbidity T (1..10)")
    args = ap.parse_args()
    args.sky_scale = (1.0, 1.0, 1.0)
    args.sky_turbidity = None
    if args.sky != "uniform":
        kind, _, t = args.sky.partition(":")
        try:
            args.sky_turbidity = float(t)
        except ValueError:
            args.sky_turbidity = float("nan")
        if kind != "hosek-wilkie" or not (1.0 <= args.sky_turbidity <= 10.0):
            fail(f"--sky {args.sky}: expected uniform or hosek-wilkie:T with T in 1..10")
    if args.direct_only and args.full_only:
        fail("--direct-only and --full-only leave nothing to render")
    if not (1 <= args.width <= 8192 and 1 <= args.height <= 8192):
        fail(f"--width {args.width} --height {args.height}: each must be in 1..8192")
    if args.spp < 1 or args.spp & (args.spp - 1):
        fail(f"--spp {args.spp}: must be a power of two >= 1 (ldsampler)")
    if args.max_depth < 3:
        fail(f"--max-depth {args.max_depth}: must be >= 3 (2 is the direct-only render)")
    if args.envmap_height < 2 or args.envmap_height % 2:
        fail(f"--envmap-height {args.envmap_height}: must be even and >= 2")

    import mitsuba as mi
    import drjit as dr
    import numpy as np

    mi.set_variant("scalar_rgb")
    twin = load_twin(args.twin)
    os.makedirs(args.out, exist_ok=True)
    la = twin["sky_irradiance"]
    ld = twin["sun_irradiance"]
    objects = [False] if args.no_object else [False, True]
    depths = ([] if args.full_only else [("direct", 2)]) + ([] if args.direct_only else [("full", args.max_depth)])
    seconds = {}
    sky_meta = {"model": "uniform"}
    if args.sky != "uniform":
        t0 = time.time()
        cal = sky_calibration(mi, twin, args.sky_turbidity, 256)
        plane, integrated = cal["white_plane"], cal["integrated"]
        worst = max(abs(p / i - 1.0) for p, i in zip(plane, integrated))
        if not worst < 0.02:
            fail(f"--sky {args.sky}: the white plane's irradiance {plane} and the integrated sky's {integrated} "
                 f"differ by {100 * worst:.1f} % (more than 2 %): the sky's frame is wrong")
        if not cal["below_over_above"] < 1e-3:
            fail(f"--sky {args.sky}: {100 * cal['below_over_above']:.2f} % of the sky is below the horizon: its up is not +Y")
        if not cal["sun_over_away"] > 1.0:
            fail(f"--sky {args.sky}: the sky is not brighter towards the sun ({cal['sun_over_away']:.3f}): the rotation is wrong")
        sky_meta = {
            "model": "hosek-wilkie",
            "turbidity": args.sky_turbidity,
            "ground_albedo": 0.3,
            "white_plane_irradiance": plane,
            "integrated_irradiance": integrated,
            "white_plane_vs_integrated_worst": worst,
            "sun_over_away": cal["sun_over_away"],
            "below_over_above": cal["below_over_above"],
            "scale": [1.0 / p for p in plane],
        }
        seconds["sky_calibration"] = round(time.time() - t0, 3)
        print(f"clear sky T={args.sky_turbidity}: white plane E = {[round(v, 4) for v in plane]}, "
              f"integrated {[round(v, 4) for v in integrated]} ({100 * worst:.2f} % apart), "
              f"towards/away from the sun {cal['sun_over_away']:.2f}", file=sys.stderr)

    def write(name, img):
        tmp = os.path.join(args.out, f".partial-{os.getpid()}-{name}")
        mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32), mi.Bitmap.PixelFormat.RGB).write(tmp)
        os.replace(tmp, os.path.join(args.out, name))

    total = len(objects) * len(depths) * 2
    done = 0
    for with_object in objects:
        suffix = "_object" if with_object else ""
        for label, depth in depths:
            args.depth = depth
            parts = {}
            for emitter in ("sky", "sun"):
                t0 = time.time()
                scene = mi.load_dict(scene_dict(mi, twin, args.twin, args, emitter, with_object))
                img = np.array(mi.render(scene, spp=args.spp, seed=args.seed), dtype=np.float32)
                if emitter == "sky" and args.sky != "uniform":
                    img = img * np.array(sky_meta["scale"], np.float32)  # unit La
                name = f"{emitter}_{label}{suffix}.exr"
                seconds[name] = round(time.time() - t0, 3)
                parts[emitter] = img
                write(name, img)
                done += 1
                print(f"[{done}/{total}] {name} {args.width}x{args.height} {args.spp} spp "
                      f"max_depth {depth}: {seconds[name]:.1f} s", file=sys.stderr)
            photo = parts["sky"] * np.array(la, np.float32) + parts["sun"] * np.array(ld, np.float32)
            write(f"photo{'' if label == 'full' else '_direct'}{suffix}.exr", photo)
    meta = {
        "format": FORMAT,
        "scene": twin["scene"],
        "renderer": "mitsuba",
        "mitsuba": mi.__version__,
        "drjit": dr.__version__,
        "variant": "scalar_rgb",
        "width": args.width,
        "height": args.height,
        "spp": args.spp,
        "sampler": "ldsampler",
        "seed": args.seed,
        "rfilter": "box",
        "max_depth_full": None if args.direct_only else args.max_depth,
        "max_depth_direct": None if args.full_only else 2,
        "envmap_height": args.envmap_height,
        "objects": objects,
        "La": la,
        "Ld": ld,
        "sun_direction": twin["sun_direction"],
        "day_cycle": twin.get("day_cycle"),
        "sky": sky_meta,
        "seconds": seconds,
    }
    tmp = os.path.join(args.out, f".partial-{os.getpid()}-reference.json")
    with open(tmp, "w") as f:
        json.dump(meta, f, indent=2)
    os.replace(tmp, os.path.join(args.out, "reference.json"))


if __name__ == "__main__":
    main()
