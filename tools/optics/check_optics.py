#!/usr/bin/env python3
"""Independent check of patina-core's spectral colours (issue #22, item 7).

Reads the measured tables in patina-core/data/optics/ with its own parser, integrates them with
the colour-science package (its CIE 1931 2-degree observer and D65, its ASTM E308 integration,
its sRGB colourspace), and compares with what `cargo run -p patina-core --example optics_report`
prints. Needs: pip install numpy colour-science. Exit status 1 on any disagreement.
"""
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
import colour  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "patina-core" / "data" / "optics"
# Tolerances: the two integrations differ in method (plain 5 nm sums against ASTM E308's
# interpolated weights) and in the sRGB matrix (IEC's rounded one against one derived from the
# primaries), which moves colours by a few 1e-4.
RGB_TOL = 5e-4
LAB_TOL = 0.1
# The film's colour moves fast with wavelength (interference): Patina samples every 5 nm and
# interpolates n, k linearly between Palik's 50 nm nodes; here every 1 nm, the same nodes.
FILM_TOL = 5e-4


def table(name):
    rows = [l.rstrip("\n").split("\t") for l in open(DATA / name) if not l.startswith("#")]
    header, body = rows[0], rows[1:]
    data = np.array([[float(x) for x in r] for r in body])
    return {h: data[:, i] for i, h in enumerate(header)}


def sd(wavelengths, values):
    keep = np.isfinite(values)
    grid = np.arange(380, 781, 1.0)
    return colour.SpectralDistribution(
        dict(zip(grid, np.interp(grid, wavelengths[keep], values[keep])))
    )


CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
D65 = colour.SDS_ILLUMINANTS["D65"]


def xyz(s):
    return colour.sd_to_XYZ(s, CMFS, D65) / 100.0


def srgb(s):
    return colour.XYZ_to_RGB(
        xyz(s), colour.RGB_COLOURSPACES["sRGB"], colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    )


def lab(s):
    white = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    return colour.XYZ_to_Lab(xyz(s), white)


def main():
    out = subprocess.run(
        ["cargo", "run", "-q", "-p", "patina-core", "--example", "optics_report"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout
    got = {l.split("\t")[0]: np.array([float(x) for x in l.split("\t")[1:]]) for l in out.splitlines()}

    jc = table("refractiveindexinfo_Cu_JohnsonChristy1972.tsv")
    n = np.interp(np.arange(380, 781, 1.0), jc["wavelength_nm"], jc["n"])
    k = np.interp(np.arange(380, 781, 1.0), jc["wavelength_nm"], jc["k"])
    f0 = ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2)
    f0_rgb = srgb(sd(np.arange(380, 781, 1.0), f0))
    want = {"copper_jc_f0_srgb": (f0_rgb, RGB_TOL), "copper_preset_f0_srgb": (f0_rgb, RGB_TOL)}
    for name, file in [
        ("cuprite_usgs", "usgs_splib07a_Cuprite_HS127.3B_BECKb_AREF.tsv"),
        ("malachite_usgs", "usgs_splib07a_Malachite_HS254.3B_BECKb_AREF.tsv"),
    ]:
        t = table(file)
        s = sd(t["wavelength_nm"], t["reflectance"])
        want[name + "_srgb"] = (srgb(s), RGB_TOL)
        want[name + "_lab"] = (lab(s), LAB_TOL)

    # Cu2O on copper, a uniform film: tmm's coherent reflectance per nm, integrated here.
    import re
    import tmm

    cu2o = table("palik_Cu2O_RibbingRoos_HOCII.tsv")
    grid = np.arange(380, 781, 1.0)
    n1 = np.interp(grid, cu2o["wavelength_nm"], cu2o["n"]) + 1j * np.interp(grid, cu2o["wavelength_nm"], cu2o["k"])
    n2 = n + 1j * k
    for name in got:
        m = re.fullmatch(r"film_(\d+)nm_cos(\d)/8", name)
        if not m:
            continue
        d, cos = float(m.group(1)), int(m.group(2)) / 8
        th = np.arccos(cos)
        r = []
        for lam, a, b in zip(grid, n1, n2):
            rs = tmm.coh_tmm("s", [1.0, a, b], [np.inf, d, np.inf], th, lam)["R"] if cos > 0 else 1.0
            rp = tmm.coh_tmm("p", [1.0, a, b], [np.inf, d, np.inf], th, lam)["R"] if cos > 0 else 1.0
            r.append(0.5 * (rs + rp))
        want[name] = (srgb(sd(grid, np.array(r))), FILM_TOL)

    failed = False
    for name, (w, tol) in want.items():
        g = got[name]
        err = np.abs(g - w).max()
        ok = err <= tol
        failed |= not ok
        print(f"{'ok ' if ok else 'BAD'} {name}: patina {np.round(g, 4)} colour-science {np.round(w, 4)} (max diff {err:.1e}, tolerance {tol})")
    if failed:
        sys.exit(1)
    print("optics colours agree with colour-science")


if __name__ == "__main__":
    main()
