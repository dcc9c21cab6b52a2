#!/usr/bin/env python3
"""Embree 4 against Patina on exactly the rays of Patina's texture-space bake.

Not part of the build or CI: a manual comparison. Needs NumPy and the Embree 4 Python binding
`embreex` (a wheel on the Python package index that bundles Embree 4 and TBB):

    pip install numpy embreex

First let Patina record its bake rays (and time its own side), then run this script on the
folder:

    cargo bench -p patina-ref-tracer --bench bake_rays -- --out /tmp/bake_rays --size 512 \\
        --threads 1,2 "$PWD/assets/maria.obj" "$PWD/assets/spot_nouv.obj"
    python3 tools/embree_bake_bench.py /tmp/bake_rays

For each `NAME.mesh` / `NAME.rays` / `NAME.occluded` / `NAME.json` in the folder (written by
`patina-ref-tracer/benches/bake_rays.rs`, which documents the format) it builds an Embree scene
over the same triangles (scene build excluded from the timing) and traces every ray with
`rtcOccluded1`, one ray after the other on this one thread (`embreex`'s `EmbreeScene.run` with
`query="OCCLUDED"`: a Cython loop around `rtcOccluded1`). The time is this thread's CPU time
(`time.thread_time`), so Embree's TBB workers, idle after the scene build, do not count; the
best of `--repeat` runs is kept. It then prints, per mesh and in a closing table:

- Patina's bare `TriangleBvh::is_occluded` on one thread and the whole bake on each recorded
  thread count (from `NAME.json`), and Embree's rays per CPU-second, with the ratio
  Patina / Embree;
- the per-call overhead of `embreex`'s loop, measured on an empty Embree scene with the same
  rays (a lower bound on what the binding adds to each query; subtract it for Embree's
  own cost);
- how often Embree and Patina agree on occluded / not occluded, per ray. Embree's default
  scene build is timed; `--robust` also times a scene with `RTC_SCENE_FLAG_ROBUST` (watertight
  edges, slower), which `embreex` sets by default.

Rays start on the surface, offset along its normal by 5e-5 (1 + |p|_max), with t in (0, t_max]:
Embree is given tnear = 0 and tfar = t_max, which is the same interval up to whether a hit at
exactly t = 0 counts, so disagreement should be limited to rays that graze an edge or vertex
at the ulp level (it is listed with a few examples).
"""

import argparse
import json
import sys
import time
from pathlib import Path

try:
    import numpy as np
except ImportError:  # pragma: no cover - manual tool
    sys.exit("embree_bake_bench: needs numpy (pip install numpy)")
try:
    from embreex import mesh_construction, rtcore_scene
except ImportError:  # pragma: no cover - manual tool
    sys.exit("embree_bake_bench: needs the Embree 4 binding embreex (pip install embreex)")


def read_mesh(path):
    raw = path.read_bytes()
    if raw[:8] != b"PATMESH1":
        raise ValueError(f"{path}: not a PATMESH1 file")
    nv, nt = np.frombuffer(raw, dtype="<u8", count=2, offset=8)
    off = 24
    verts = np.frombuffer(raw, dtype="<f4", count=int(nv) * 3, offset=off).reshape(-1, 3)
    off += int(nv) * 12
    tris = np.frombuffer(raw, dtype="<u4", count=int(nt) * 3, offset=off).reshape(-1, 3)
    return np.ascontiguousarray(verts, dtype=np.float32), np.ascontiguousarray(tris, dtype=np.int32)


def read_rays(path):
    raw = path.read_bytes()
    if raw[:8] != b"PATRAYS1":
        raise ValueError(f"{path}: not a PATRAYS1 file")
    (n,) = np.frombuffer(raw, dtype="<u8", count=1, offset=8)
    r = np.frombuffer(raw, dtype="<f4", count=int(n) * 7, offset=16).reshape(-1, 7)
    origins = np.ascontiguousarray(r[:, 0:3], dtype=np.float32)
    directions = np.ascontiguousarray(r[:, 3:6], dtype=np.float32)
    tmax = np.ascontiguousarray(r[:, 6], dtype=np.float32)
    return origins, directions, tmax


def occluded_embree(scene, origins, directions, tmax, repeat):
    """Occlusion flags and the best thread CPU time over `repeat` runs."""
    # The first call commits (builds) the scene: keep it out of the timing.
    scene.run(origins[:1], directions[:1], dists=tmax[:1].copy(), query="OCCLUDED")
    best = float("inf")
    flags = None
    for _ in range(repeat):
        dists = tmax.copy()  # embreex writes into a given distance array in other modes
        t0 = time.thread_time()
        ids = scene.run(origins, directions, dists=dists, query="OCCLUDED")
        best = min(best, time.thread_time() - t0)
        flags = ids == 0  # 0 = occluded, -1 = not
    return flags, best


def build_scene(verts, tris, robust):
    scene = rtcore_scene.EmbreeScene(robust=robust)
    mesh_construction.TriangleMesh(scene, verts, tris)
    return scene


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path, help="the --out folder of the bake_rays bench")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per query set (best kept)")
    ap.add_argument("--robust", action="store_true", help="also time a RTC_SCENE_FLAG_ROBUST scene")
    ap.add_argument("--limit", type=int, default=0, help="use only the first N rays of each mesh")
    a = ap.parse_args()

    names = sorted(p.stem for p in a.folder.glob("*.rays"))
    if not names:
        sys.exit(f"embree_bake_bench: no .rays files in {a.folder}")
    rows = []
    for name in names:
        info = json.loads((a.folder / f"{name}.json").read_text())
        verts, tris = read_mesh(a.folder / f"{name}.mesh")
        origins, directions, tmax = read_rays(a.folder / f"{name}.rays")
        patina = np.fromfile(a.folder / f"{name}.occluded", dtype=np.uint8).astype(bool)
        if len(patina) != len(tmax):
            sys.exit(f"embree_bake_bench: {name}: {len(patina)} flags for {len(tmax)} rays")
        if a.limit:
            origins, directions, tmax, patina = (
                origins[: a.limit], directions[: a.limit], tmax[: a.limit], patina[: a.limit]
            )
        n = len(tmax)
        # Patina's own times are for all the recorded rays.
        scale = n / info["rays"]

        empty = rtcore_scene.EmbreeScene(robust=False)
        _, overhead = occluded_embree(empty, origins, directions, tmax, a.repeat)
        variants = [("embree", False)] + ([("embree robust", True)] if a.robust else [])
        results = {}
        for label, robust in variants:
            scene = build_scene(verts, tris, robust)
            flags, cpu = occluded_embree(scene, origins, directions, tmax, a.repeat)
            agree = np.count_nonzero(flags == patina)
            results[label] = (flags, cpu, agree)

        print(f"{name}: {len(tris)} triangles, {n} rays, {info['size']}^2 texels, "
              f"{info['rays_per_texel']} rays/texel, t_max {info['max_distance']}")
        bare = n / (info["bare_cpu_s"] * scale) * 1e-6
        print(f"  patina TriangleBvh::is_occluded, 1 thread: {bare:.2f} M rays/CPU-s")
        if "bare_batch_cpu_s" in info:
            batch = n / (info["bare_batch_cpu_s"] * scale) * 1e-6
            print(f"  patina TriangleBvh::occluded_batch (64 rays per call), 1 thread: "
                  f"{batch:.2f} M rays/CPU-s")
        bakes = []
        for b in info["bakes"]:
            rate = n / (b["cpu_s"] * scale) * 1e-6
            bakes.append((b["threads"], rate))
            print(f"  patina bake_texture, {b['threads']} thread(s): {rate:.2f} M rays/CPU-s, "
                  f"{info['rays'] / b['wall_s'] * 1e-6:.2f} M rays/s wall")
        print(f"  embreex loop overhead (empty scene): {overhead / n * 1e9:.1f} ns/ray")
        for label, (flags, cpu, agree) in results.items():
            rate = n / cpu * 1e-6
            own = n / max(cpu - overhead, 1e-12) * 1e-6
            print(f"  {label}, 1 thread: {rate:.2f} M rays/CPU-s ({own:.2f} without the loop "
                  f"overhead); {100 * np.count_nonzero(flags) / n:.2f}% occluded")
            print(f"    agreement with patina: {agree}/{n} = {agree / n:.6f}; "
                  f"occluded only by embree {np.count_nonzero(flags & ~patina)}, "
                  f"only by patina {np.count_nonzero(~flags & patina)}")
            for i in np.flatnonzero(flags != patina)[:3]:
                print(f"      ray {i}: o={origins[i].tolist()} d={directions[i].tolist()} "
                      f"tmax={float(tmax[i])} embree={bool(flags[i])} patina={bool(patina[i])}")
        emb = n / results["embree"][1] * 1e-6
        rows.append((name, len(tris), n, bare, bakes, emb, results["embree"][2] / n))

    print()
    print("| mesh | triangles | rays | Patina bare, 1 thread | Patina bake, 1 thread | "
          "Embree 4, 1 thread | bare / Embree | bake / Embree | agreement |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, nt, n, bare, bakes, emb, agree in rows:
        one = next((r for t, r in bakes if t == 1), float("nan"))
        print(f"| {name} | {nt} | {n} | {bare:.2f} M/CPU-s | {one:.2f} M/CPU-s | "
              f"{emb:.2f} M/CPU-s | {bare / emb:.2f}x | {one / emb:.2f}x | {agree:.6f} |")


if __name__ == "__main__":
    main()
