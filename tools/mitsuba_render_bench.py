#!/usr/bin/env python3
"""Mitsuba 3 renders the scene of Patina's render benchmark, for timing the two side by side.

Patina's benchmark (`cargo bench -p patina-ref-tracer --bench render`) renders
examples/scenes/statue.toml at 512x512, 16 spp, 3 scattering events, box filter. This script reads
the same scene file (camera, sky, sun, the statue mesh and its transform, the ground's albedo) and
renders it with Mitsuba 3's `path` integrator:

- the statue is a rough conductor (GGX alpha 0.2, Patina's copper eta and k): Mitsuba has no
  layered-patina BSDF, and a rough metal is the closest material with the same sampling work;
- the ground is a 200 m square (Patina's plane is infinite), diffuse with the scene's albedo;
- Patina's `max_depth` counts scattering events, Mitsuba's path vertices: depth 3 = max_depth 4;
- independent sampler, box filter, linear RGB EXR out.

The first render of a JIT variant (`llvm_ad_rgb`) compiles kernels; it is done once untimed, then
the script times `--runs` renders and prints each and the median. Timings only mean something
on an otherwise idle machine.

Run (not part of CI):

    pip install mitsuba          # llvm_ad_rgb also needs LLVM: apt-get install -y libllvm19
    python3 tools/mitsuba_render_bench.py [--variant llvm_ad_rgb] [--size 512] [--spp 16]
        [--depth 3] [--runs 3] [--mesh-only] [--out mitsuba_statue.exr]

`--mesh-only` drops the ground and the sky's background from the picture by framing the statue
alone (the camera moves to a third of its distance), the "mesh-only" comparison; Patina's side of
it is the same scene file with the same `look_from` change.

Also from here: `--write-patina-scene PATH` writes a Patina scene with the statue as the same
plain rough copper conductor (no aging) and the same --size, --spp, --depth and --mesh-only, so
both renderers can be timed on identical materials:

    python3 tools/mitsuba_render_bench.py --write-patina-scene /tmp/statue_copper.toml
    patina render /tmp/statue_copper.toml ...   # the CLI's own timing

`--light-sampling one` writes that scene with `light_sampling = "one"`: one shadow ray per
vertex, as Mitsuba's `path` integrator traces (it picks one emitter per vertex); the default
`all` traces one per light (sun and sky: two).
"""

import argparse
import os
import statistics
import sys
import time
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, "examples", "scenes", "statue.toml")

# Patina's copper preset (the same values as tools/mitsuba_compare.py), GGX alpha 0.2.
ETA, K, ALPHA = (0.2004, 0.9240, 1.1022), (3.9129, 2.4528, 2.1422), 0.2


def load_scene(path):
    """The parts of a Patina scene file this comparison uses, with paths made absolute."""
    with open(path, "rb") as f:
        s = tomllib.load(f)
    base = os.path.dirname(os.path.abspath(path))
    cam = s["camera"]
    out = {
        "eye": cam["look_from"],
        "target": cam["look_at"],
        "up": cam.get("up", [0.0, 1.0, 0.0]),
        "vfov": cam["vfov"],
        "sky": None,
        "sun": None,
        "mesh": None,
        "ground": None,
    }
    for light in s.get("lights", []):
        if light["type"] == "sky":
            out["sky"] = light["radiance"]
        elif light["type"] == "directional":
            out["sun"] = (light["direction"], light["irradiance"])
        else:
            sys.exit(f"{path}: light type {light['type']!r} is not handled by this script")
    for obj in s["objects"]:
        if "mesh" in obj:
            out["mesh"] = {
                "file": os.path.normpath(os.path.join(base, obj["mesh"])),
                "scale": obj.get("scale", 1.0),
                "rotate_y": obj.get("rotate_y", 0.0),
                "translate": obj.get("translate", [0.0, 0.0, 0.0]),
            }
        elif "plane" in obj:
            mat = s["materials"][obj["material"]]
            if mat["type"] != "diffuse":
                sys.exit(f"{path}: the ground material must be diffuse, got {mat['type']!r}")
            plane = obj["plane"]
            if [abs(c) for c in plane["normal"]] != [0.0, 1.0, 0.0]:
                sys.exit(f"{path}: the ground must be horizontal, normal {plane['normal']}")
            out["ground"] = {"y": plane["point"][1], "albedo": mat["albedo"]}
    if out["mesh"] is None:
        sys.exit(f"{path}: no mesh object")
    return out


def mesh_only_eye(scene):
    """The eye moved to a third of its distance from the target: the statue fills the frame."""
    e, t = scene["eye"], scene["target"]
    return [t[i] + (e[i] - t[i]) / 3.0 for i in range(3)]


def mitsuba_scene(mi, scene, size, spp, depth, mesh_only):
    T = mi.ScalarTransform4f
    m = scene["mesh"]
    eye = mesh_only_eye(scene) if mesh_only else scene["eye"]
    # Patina: p' = translate + rotate_y(scale * p).
    to_world = (
        T()
        .translate(m["translate"])
        .rotate([0, 1, 0], m["rotate_y"])
        .scale(m["scale"])
    )
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": depth + 1},
        "camera": {
            "type": "perspective",
            "fov": scene["vfov"],
            "fov_axis": "y",
            "to_world": T().look_at(origin=eye, target=scene["target"], up=scene["up"]),
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {
                "type": "hdrfilm",
                "width": size,
                "height": size,
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
        },
        "statue": {
            "type": "obj",
            "filename": m["file"],
            "to_world": to_world,
            "bsdf": {
                "type": "roughconductor",
                "distribution": "ggx",
                "alpha": ALPHA,
                "eta": {"type": "rgb", "value": list(ETA)},
                "k": {"type": "rgb", "value": list(K)},
            },
        },
    }
    if scene["sky"] is not None:
        d["sky"] = {"type": "constant", "radiance": {"type": "rgb", "value": scene["sky"]}}
    if scene["sun"] is not None:
        direction, irradiance = scene["sun"]
        # Mitsuba's `direction` is also the way the light travels.
        d["sun"] = {
            "type": "directional",
            "direction": direction,
            "irradiance": {"type": "rgb", "value": irradiance},
        }
    g = scene["ground"]
    if g is not None and not mesh_only:
        d["ground"] = {
            "type": "rectangle",
            "to_world": T().translate([0, g["y"], 0]).rotate([1, 0, 0], -90).scale([100, 100, 1]),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": g["albedo"]}},
        }
    return mi.load_dict(d)


def write_patina_scene(scene, path, mesh_only, size, spp, depth, light_sampling="all"):
    """A Patina scene with the statue as the same plain rough copper, no aging."""
    f = lambda v: ", ".join(repr(float(x)) for x in v)  # noqa: E731
    eye = mesh_only_eye(scene) if mesh_only else scene["eye"]
    m = scene["mesh"]
    lines = [
        "[camera]",
        f"look_from = [{f(eye)}]",
        f"look_at = [{f(scene['target'])}]",
        f"up = [{f(scene['up'])}]",
        f"vfov = {float(scene['vfov'])!r}",
        f"resolution = [{size}, {size}]",
        "",
    ]
    if scene["sky"] is not None:
        lines += ["[[lights]]", 'type = "sky"', f"radiance = [{f(scene['sky'])}]", ""]
    if scene["sun"] is not None:
        direction, irradiance = scene["sun"]
        lines += [
            "[[lights]]",
            'type = "directional"',
            f"direction = [{f(direction)}]",
            f"irradiance = [{f(irradiance)}]",
            "",
        ]
    lines += [
        "[materials.copper]",
        'type = "conductor"',
        f"eta = [{f(ETA)}]",
        f"k = [{f(K)}]",
        f"roughness = {ALPHA!r}",
        "",
        "[[objects]]",
        'name = "statue"',
        f"mesh = {m['file']!r}".replace("'", '"'),
        'material = "copper"',
        f"scale = {float(m['scale'])!r}",
        f"rotate_y = {float(m['rotate_y'])!r}",
        f"translate = [{f(m['translate'])}]",
        "",
    ]
    g = scene["ground"]
    if g is not None and not mesh_only:
        lines += [
            "[materials.ground]",
            'type = "diffuse"',
            f"albedo = [{f(g['albedo'])}]",
            "",
            "[[objects]]",
            'name = "ground"',
            f"plane = {{ point = [0.0, {float(g['y'])!r}, 0.0], normal = [0.0, 1.0, 0.0] }}",
            'material = "ground"',
            "",
        ]
    lines += [
        "[render]",
        f"spp = {spp}",
        f"max_depth = {depth}",
        "seed = 1",
        f'light_sampling = "{light_sampling}"',
        "",
    ]
    tmp = path + ".tmp"
    with open(tmp, "w") as out:
        out.write("\n".join(lines))
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default=SCENE)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--depth", type=int, default=3, help="scattering events, as Patina counts")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=0, help="0: all cores")
    ap.add_argument("--mesh-only", action="store_true")
    ap.add_argument("--out", default="mitsuba_statue.exr")
    ap.add_argument("--write-patina-scene", metavar="PATH")
    ap.add_argument(
        "--light-sampling",
        choices=["all", "one"],
        default="all",
        help="Patina scene only: shadow rays to every light per vertex, or to one",
    )
    a = ap.parse_args()
    if a.size < 1 or a.spp < 1 or a.depth < 1 or a.runs < 1:
        sys.exit("--size, --spp, --depth and --runs must be >= 1")

    scene = load_scene(a.scene)
    if a.write_patina_scene:
        write_patina_scene(
            scene, a.write_patina_scene, a.mesh_only, a.size, a.spp, a.depth, a.light_sampling
        )
        print(f"wrote {a.write_patina_scene}")
        return

    import drjit as dr
    import mitsuba as mi

    mi.set_variant(a.variant)
    if a.threads > 0:
        dr.set_thread_count(a.threads)
    t0 = time.perf_counter()
    s = mitsuba_scene(mi, scene, a.size, a.spp, a.depth, a.mesh_only)
    print(f"scene load (mesh + BVH build): {time.perf_counter() - t0:.3f} s")

    def render():
        start = time.perf_counter()
        image = mi.render(s, spp=a.spp)
        # JIT variants evaluate lazily: force the image before stopping the clock.
        dr.eval(image)
        dr.sync_thread()
        return image, time.perf_counter() - start

    image, warm = render()
    print(f"warm-up render (includes kernel compilation): {warm:.3f} s")
    times = []
    for i in range(a.runs):
        image, t = render()
        times.append(t)
        print(f"run {i + 1}: {t:.3f} s")
    print(
        f"{mi.__version__} {a.variant}, {a.size}x{a.size}, {a.spp} spp, depth {a.depth}"
        f"{', mesh only' if a.mesh_only else ''}: median {statistics.median(times):.3f} s"
    )
    mi.util.write_bitmap(a.out, image, write_async=False)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
