#!/usr/bin/env python3
"""Patina against an independent renderer: Mitsuba 3 renders the same scene.

The scene: a copper-like rough conductor sphere (GGX alpha 0.2, Patina's copper eta and k) and a
white diffuse sphere (albedo 0.8) on a white diffuse ground (albedo 0.8), lit only by
assets/hdri/city.exr (the sun is in the map). Both renderers write linear EXRs (no display
transform); the script compares the mean radiance of regions (each sphere's interior, the
ground around them, the background) channel by channel.

Run (not part of CI; needs Mitsuba 3 from PyPI, whose `scalar_rgb` variant needs no LLVM):

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba numpy
    cargo build --release -p patina-cli --bin patina
    /tmp/mi/bin/python tools/mitsuba_compare.py [--patina PATH] [--spp N] [--out DIR]

Measured on a 2-core x86-64 VM (Mitsuba 3.9.1 scalar_rgb, 160x120, 1024 spp both, Patina
max_depth 8 = Mitsuba max_depth 9): see MEASURED below; the check passes when every region's
mean is within 2% in every channel.

Known differences, both small here: Mitsuba's rough conductor uses the separable Smith
masking-shadowing G1(wi) G1(wo), Patina the height-correlated form (Heitz 2014), which is
slightly brighter at grazing angles; Mitsuba's ground is a 200 m square, Patina's an infinite
plane.
"""

# MEASURED (--spp 1024, 160x120): mean linear RGB per region, and the largest relative
# difference of a channel.
#   region                    pixels  Patina                    Mitsuba                   diff
#   copper sphere                800  (2.2350, 1.2095, 0.7303)  (2.2283, 1.2058, 0.7277)  0.36%
#   white sphere                 800  (2.1568, 1.7937, 1.2903)  (2.1494, 1.7882, 1.2868)  0.34%
#   ground near the spheres     7400  (2.0896, 1.7490, 1.3059)  (2.0893, 1.7488, 1.3056)  0.02%
#   background (sky)            6240  (0.2333, 0.2056, 0.1574)  (0.2329, 0.2053, 0.1571)  0.19%
# worst 0.36%: PASS at 2%. (At 64 spp: worst 0.52%.)
#
# The first run of this script found a real bug: Blender's HDRIs are DWAB-compressed and the
# Rust `exr` crate decoded their colours wrongly (the sky 39% too blue, 15% too dim in red against
# OpenEXR). Patina now refuses DWA-compressed maps and assets/hdri holds lossless re-encodings.

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np
import mitsuba as mi

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HDRI = os.path.join(ROOT, "assets", "hdri", "city.exr")

WIDTH, HEIGHT, VFOV = 160, 120, 40.0
EYE, TARGET, UP = (0.0, 1.2, 5.0), (0.0, 0.6, 0.0), (0.0, 1.0, 0.0)
COPPER = dict(center=(-0.65, 0.6, 0.0), radius=0.6)
WHITE = dict(center=(0.65, 0.6, 0.0), radius=0.6)
ETA, K, ALPHA = (0.2004, 0.9240, 1.1022), (3.9129, 2.4528, 2.1422), 0.2
ALBEDO = 0.8
PATINA_DEPTH = 8

PATINA_SCENE = """
[camera]
look_from = [{eye}]
look_at = [{target}]
up = [{up}]
vfov = {vfov}
resolution = [{w}, {h}]

[[lights]]
type = "environment"
image = "{hdri}"

[materials.copper]
type = "conductor"
eta = [{eta}]
k = [{k}]
roughness = {alpha}

[materials.white]
type = "diffuse"
albedo = [{a}, {a}, {a}]

[[objects]]
name = "copper_sphere"
sphere = {{ center = [{cc}], radius = {cr} }}
material = "copper"

[[objects]]
name = "white_sphere"
sphere = {{ center = [{wc}], radius = {wr} }}
material = "white"

[[objects]]
name = "ground"
plane = {{ point = [0, 0, 0], normal = [0, 1, 0] }}
material = "white"

[render]
spp = {spp}
max_depth = {depth}
seed = 1
"""


def fmt(v):
    return ", ".join(repr(float(x)) for x in v)


def render_patina(patina, spp, out):
    scene = os.path.join(out, "compare.toml")
    with open(scene, "w") as f:
        f.write(PATINA_SCENE.format(
            eye=fmt(EYE), target=fmt(TARGET), up=fmt(UP), vfov=VFOV, w=WIDTH, h=HEIGHT,
            hdri=HDRI, eta=fmt(ETA), k=fmt(K), alpha=ALPHA, a=ALBEDO,
            cc=fmt(COPPER["center"]), cr=COPPER["radius"],
            wc=fmt(WHITE["center"]), wr=WHITE["radius"], spp=spp, depth=PATINA_DEPTH))
    png = os.path.join(out, "patina.png")
    subprocess.run([patina, "render", scene, "-o", png], check=True)
    return np.array(mi.Bitmap(os.path.join(out, "patina.exr")), dtype=np.float64)[:, :, :3]


def render_mitsuba(spp, out):
    mi.set_variant("scalar_rgb")
    T = mi.ScalarTransform4f
    white = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [ALBEDO] * 3}}
    scene = mi.load_dict({
        "type": "scene",
        # Mitsuba counts the camera vertex: max_depth 9 is 8 scattering events, as Patina's 8.
        "integrator": {"type": "path", "max_depth": PATINA_DEPTH + 1},
        "sensor": {
            "type": "perspective",
            "fov": VFOV,
            "fov_axis": "y",
            "to_world": T().look_at(origin=EYE, target=TARGET, up=UP),
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {"type": "hdrfilm", "width": WIDTH, "height": HEIGHT,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        },
        "sky": {"type": "envmap", "filename": HDRI},
        "copper": {
            "type": "sphere", "center": COPPER["center"], "radius": COPPER["radius"],
            "bsdf": {"type": "roughconductor", "distribution": "ggx", "alpha": ALPHA,
                     "eta": {"type": "rgb", "value": list(ETA)},
                     "k": {"type": "rgb", "value": list(K)}},
        },
        "white": {"type": "sphere", "center": WHITE["center"], "radius": WHITE["radius"],
                  "bsdf": white},
        "ground": {"type": "rectangle",
                   "to_world": T().rotate([1, 0, 0], -90).scale([100, 100, 1]),
                   "bsdf": white},
    })
    image = mi.render(scene, spp=spp)
    mi.util.write_bitmap(os.path.join(out, "mitsuba.exr"), image, write_async=False)
    return np.array(image, dtype=np.float64)[:, :, :3]


def camera_rays():
    """Unit ray directions through pixel centres of a pinhole camera (row 0 at the top)."""
    eye, target, up = (np.array(v, dtype=np.float64) for v in (EYE, TARGET, UP))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    half = np.tan(np.radians(VFOV) / 2)
    x = ((np.arange(WIDTH) + 0.5) / WIDTH * 2 - 1) * half * WIDTH / HEIGHT
    y = (1 - (np.arange(HEIGHT) + 0.5) / HEIGHT * 2) * half
    d = forward + x[None, :, None] * right + y[:, None, None] * true_up
    return eye, d / np.linalg.norm(d, axis=2, keepdims=True)


def regions():
    """Boolean masks of each sphere's interior (away from its silhouette), the ground and the
    background, from ray casting the analytic scene."""
    eye, d = camera_rays()
    masks, t_hit = {}, np.full((HEIGHT, WIDTH), np.inf)
    for name, s in (("copper sphere", COPPER), ("white sphere", WHITE)):
        oc = eye - np.array(s["center"])
        b = (d * oc).sum(axis=2)
        disc = b * b - (oc @ oc - s["radius"] ** 2)
        t = -b - np.sqrt(np.maximum(disc, 0))
        # Keep rays whose closest approach lies within 85% of the radius: no edge pixels.
        closest = np.sqrt(np.maximum(oc @ oc - b * b, 0))
        masks[name] = (disc > 0) & (closest < 0.85 * s["radius"])
        t_hit = np.where(disc > 0, np.minimum(t_hit, t), t_hit)
    t_ground = np.where(d[:, :, 1] < -1e-3, -eye[1] / np.minimum(d[:, :, 1], -1e-3), np.inf)
    hit_ground = (t_ground < t_hit) & np.isfinite(t_ground)
    p = eye + d * np.where(np.isfinite(t_ground), t_ground, 0)[:, :, None]
    near = np.hypot(p[:, :, 0], p[:, :, 2]) < 3.0
    masks["ground near the spheres"] = hit_ground & near & ~np.isinf(t_ground)
    masks["background (sky)"] = ~hit_ground & ~np.isfinite(t_hit)
    # Neighbourhood erosion against a pixel of silhouette misalignment.
    for k, m in masks.items():
        e = m.copy()
        e[1:, :] &= m[:-1, :]
        e[:-1, :] &= m[1:, :]
        e[:, 1:] &= m[:, :-1]
        e[:, :-1] &= m[:, 1:]
        masks[k] = e
    return masks


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    ap.add_argument("--patina", default=os.path.join(target, "release", "patina"))
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="patina-mitsuba-")
    os.makedirs(out, exist_ok=True)
    mitsuba = render_mitsuba(args.spp, out)
    patina = render_patina(args.patina, args.spp, out)
    worst = 0.0
    print(f"{'region':26} {'pixels':>6}  {'Patina':>26}  {'Mitsuba':>26}  max rel. diff")
    for name, m in regions().items():
        a, b = patina[m].mean(axis=0), mitsuba[m].mean(axis=0)
        rel = np.abs(a - b) / np.maximum(b, 1e-9)
        worst = max(worst, rel.max())
        print(f"{name:26} {m.sum():6d}  {np.array2string(a, precision=4):>26}  "
              f"{np.array2string(b, precision=4):>26}  {100 * rel.max():.2f}%")
    print(f"images in {out}; worst {100 * worst:.2f}% ({'PASS' if worst < 0.02 else 'FAIL'} at 2%)")
    return 0 if worst < 0.02 else 1


if __name__ == "__main__":
    sys.exit(main())
