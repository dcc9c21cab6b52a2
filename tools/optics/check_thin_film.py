#!/usr/bin/env python3
"""patina-core's thin-film reflectance against an independent implementation: the `tmm` package
(S. J. Byrnes, https://pypi.org/project/tmm/, arXiv:1603.02720).

Needs a Python with tmm and numpy:

    pip install tmm numpy
    python3 tools/optics/check_thin_film.py          # from the repository root

It runs `cargo run -q -p patina-core --example thin_film_cases`, which prints a TSV of cases
(Cu2O-like films at 400, 550 and 650 nm on copper-like substrates, and non-absorbing films;
thicknesses 0-300 nm, 0-80 degrees), and recomputes every row:

- coherent:   tmm.coh_tmm(pol, [n0, film, substrate], [inf, d, inf], theta, lambda)['R']
- incoherent: tmm.inc_tmm(pol, same, same, ['i', 'i', 'i'], theta, lambda)['R']
- averaged (rows with d >= 40 nm at 0 and 60 degrees): tmm's coherent R averaged over the
  Gaussian thickness distribution (mean d, sigma = 0.2 d, clamped at 0) by a 241-node midpoint
  rule over +-6 sigma, whose nodes resolve every interference harmonic that matters.

It fails (exit 1) if any |dR| exceeds 1e-6 and prints the worst case of each kind.
"""

import math
import os
import subprocess
import sys

import importlib.metadata

import numpy as np
import tmm

TOLERANCE = {"coherent": 1e-6, "incoherent": 1e-6, "averaged": 1e-6}
AVERAGE_NODES = 241
AVERAGE_HALF_WIDTH = 6.0


def rows():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    cmd = ["cargo", "run", "-q", "-p", "patina-core", "--example", "thin_film_cases"]
    out = subprocess.run(cmd, cwd=root, check=True, capture_output=True, text=True).stdout
    lines = out.strip().splitlines()
    header = lines[0].split("\t")
    for line in lines[1:]:
        yield dict(zip(header, map(float, line.split("\t"))))


def averaged(pol, n_list, mean, sigma, th, lam):
    t = -AVERAGE_HALF_WIDTH + 2 * AVERAGE_HALF_WIDTH * (np.arange(AVERAGE_NODES) + 0.5) / AVERAGE_NODES
    w = np.exp(-0.5 * t * t)
    r = [tmm.coh_tmm(pol, n_list, [np.inf, max(mean + sigma * ti, 0.0), np.inf], th, lam)["R"] for ti in t]
    return float(np.dot(w, r) / w.sum())


def main():
    worst = {kind: (0.0, None) for kind in TOLERANCE}
    counts = {kind: 0 for kind in TOLERANCE}
    for row in rows():
        lam, d, th = row["lambda_nm"], row["d_nm"], math.radians(row["theta_deg"])
        n_list = [row["n0"], complex(row["film_n"], row["film_k"]), complex(row["sub_n"], row["sub_k"])]
        d_list = [np.inf, d, np.inf]
        for pol in "sp":
            want = {
                "coherent": tmm.coh_tmm(pol, n_list, d_list, th, lam)["R"],
                "incoherent": tmm.inc_tmm(pol, n_list, d_list, ["i", "i", "i"], th, lam)["R"],
            }
            if d >= 40 and row["theta_deg"] in (0.0, 60.0):
                want["averaged"] = averaged(pol, n_list, d, row["sigma_nm"], th, lam)
            got = {
                "coherent": row["R" + pol + "_coh"],
                "incoherent": row["R" + pol + "_inc"],
                "averaged": row["R" + pol + "_avg"],
            }
            for kind, w in want.items():
                counts[kind] += 1
                diff = abs(got[kind] - w)
                if not diff <= worst[kind][0]:  # also catches NaN
                    worst[kind] = (diff, dict(row, pol=pol, patina=got[kind], tmm=w))

    failed = False
    for kind, (diff, case) in worst.items():
        ok = diff <= TOLERANCE[kind]
        failed |= not ok
        where = ""
        if case is not None:
            where = (
                f" at {case['lambda_nm']:g} nm, d = {case['d_nm']:g} nm, {case['theta_deg']:g} deg, "
                f"{case['pol']}, film {case['film_n']:g}+{case['film_k']:g}i on "
                f"{case['sub_n']:g}+{case['sub_k']:g}i: patina {case['patina']:.12f}, tmm {case['tmm']:.12f}"
            )
        print(f"{kind:<10} {counts[kind]:4d} values, worst |dR| = {diff:.2e}{where}{'' if ok else '  FAIL'}")
    summary = ", ".join(f"{k} {worst[k][0]:.1e}" for k in TOLERANCE)
    version = importlib.metadata.version("tmm")
    verdict = "FAIL" if failed else "ok"
    print(f"{verdict}: patina-core thin film vs tmm {version}, worst |dR|: {summary}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
