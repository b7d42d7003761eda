#!/usr/bin/env python3
"""Compare `aeroplant dlm` (our AIC Q_jj) with panelaero's DLM on further geometries.

It installs nothing. Make a scratch venv outside the repository first:

    python3 -m venv /tmp/pa-venv && /tmp/pa-venv/bin/pip install panelaero numpy

and run, from the repository root, with the release binary built (`cargo build --release
--bin aeroplant`):

    /tmp/pa-venv/bin/python tools/dlm/compare_panelaero.py [--aeroplant target/release/aeroplant]
        [--time-male-uav]

For each geometry (a swept tapered wing at Mach 0.5 and 0.9; the male-uav panel model at its
Mach 0.15) and each k it prints max |Q_ours - Q_panelaero| / max |Q_panelaero| against
panelaero's parabolic method (its default, Laschka's integrals) and its quartic method
(Desmarais's integrals). Our default is the quartic method; `--spanwise parabolic --integrals
laschka` is run as well, so each of our two methods meets its panelaero counterpart.
panelaero's k is omega/V (1/m), ours omega*b/V: the script converts with the file's b.
`--time-male-uav` times panelaero's `DLM.calc_Qjjs` on the 736 panels x 14 k.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile

import numpy as np
from panelaero import DLM


def aerogrid(panels):
    """panelaero's aerogrid from corner lists (P1 front-left, P2 rear-left, P3 rear-right, P4 front-right)."""
    p = np.asarray(panels, float)
    l1, l2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 3]
    b1, b2 = p[:, 3] - p[:, 0], p[:, 2] - p[:, 1]
    lm, bm = (l1 + l2) / 2, (b1 + b2) / 2
    n = np.cross(l1, b1)
    n /= np.linalg.norm(n, axis=1)[:, None]
    load = p[:, 0] + 0.25 * lm + 0.5 * b1
    return {
        "offset_j": p[:, 0] + 0.75 * lm + 0.5 * b1,
        "offset_l": load,
        "offset_k": load.copy(),
        "offset_P1": p[:, 0] + 0.25 * l1,
        "offset_P3": p[:, 3] + 0.25 * l2,
        "N": n,
        "A": np.linalg.norm(np.cross(lm, bm), axis=1),
        "l": lm[:, 0],
        "n": len(p),
    }


def swept_tapered_wing(semispan=3.0, c_root=1.2, c_tip=0.5, sweep_le_deg=30.0, dihedral_deg=5.0, nx=6, ny=12):
    """Both halves of a swept, tapered wing with dihedral: nx x ny panels per side."""
    t = np.tan(np.radians(sweep_le_deg))
    cg, sg = np.cos(np.radians(dihedral_deg)), np.sin(np.radians(dihedral_deg))

    def station(eta, side):
        s = eta * semispan
        return np.array([s * t, side * s * cg, s * sg]), c_root + eta * (c_tip - c_root)

    strips = [(-1, (j + 1) / ny, j / ny) for j in reversed(range(ny))] + [(1, j / ny, (j + 1) / ny) for j in range(ny)]
    panels = []
    for side, el, er in strips:
        (ll, cl), (lr, cr) = station(el, side), station(er, side)
        for i in range(nx):
            f0, f1 = i / nx, (i + 1) / nx
            at = lambda le, c, f: [le[0] + f * c, le[1], le[2]]
            panels.append([at(ll, cl, f0), at(ll, cl, f1), at(lr, cr, f1), at(lr, cr, f0)])
    return panels, 0.25 * (c_root + c_tip)


def ours(exe, panels_path, mach, ks, extra):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "aic.npz")
        cmd = [exe, "dlm", panels_path, "--mach", str(mach), "--k", ",".join(str(k) for k in ks), "-o", out] + extra
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with zipfile.ZipFile(out) as z:
            with z.open("Qjj.npy") as f:
                return np.load(f)


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aeroplant", default="target/release/aeroplant")
    ap.add_argument("--time-male-uav", action="store_true")
    a = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    male = os.path.join(root, "config/cases/male-uav/dlm/panels.json")
    ks = [0.0, 0.1, 0.5, 1.0, 2.0]
    with tempfile.TemporaryDirectory() as d:
        wing, b = swept_tapered_wing()
        wpath = os.path.join(d, "swept_tapered.json")
        json.dump({"panels": wing, "b_ref_semichord": b}, open(wpath, "w"))
        pm = json.load(open(male))
        cases = [
            ("swept tapered wing (30 deg LE sweep, taper 0.42, 5 deg dihedral, 144 panels)", wpath, wing, b, 0.5),
            ("swept tapered wing", wpath, wing, b, 0.9),
            ("male-uav (736 panels, 45 deg anhedral V-tail)", male, pm["panels"], pm["b_ref_semichord"], 0.15),
        ]
        print("| geometry | Mach | k | ours (quartic, Desmarais) vs panelaero quartic | ours (parabolic, Laschka) vs panelaero parabolic | ours (quartic) vs panelaero parabolic |")
        print("|---|---|---|---|---|---|")
        for name, path, panels, b, mach in cases:
            g = aerogrid(panels)
            q_quart = ours(a.aeroplant, path, mach, ks, [])
            q_parab = ours(a.aeroplant, path, mach, ks, ["--spanwise", "parabolic", "--integrals", "laschka"])
            for i, k in enumerate(ks):
                pa_par = DLM.calc_Qjj(g, mach, k / b, method="parabolic")
                pa_qua = DLM.calc_Qjj(g, mach, k / b, method="quartic") if k > 0 else pa_par
                print(f"| {name} | {mach} | {k} | {rel(q_quart[i], pa_qua):.2e} | {rel(q_parab[i], pa_par):.2e} | {rel(q_quart[i], pa_par):.2e} |")
                sys.stdout.flush()
    if a.time_male_uav:
        g = aerogrid(pm["panels"])
        kp = [k / pm["b_ref_semichord"] for k in pm["k"]]
        t = time.time()
        DLM.calc_Qjjs(g, [pm["mach"]], kp)
        print(f"panelaero DLM.calc_Qjjs, male-uav {len(pm['panels'])} panels x {len(kp)} k: {time.time() - t:.1f} s")


if __name__ == "__main__":
    main()
