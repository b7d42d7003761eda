#!/usr/bin/env python3
"""Nondimensional 2-DOF pitch-plunge typical section: case directories for aeroplant.

Writes, in the repository's case format (manifest.toml + ASCII OP4 structure.op4 / aero.op4 +
README.md), the classical flat-plate typical section in incompressible flow:

    tests/fixtures/cases/typical_section_jones         R.T. Jones' approximation of C(k), k <= 2
    tests/fixtures/cases/typical_section_theodorsen    exact Theodorsen C(k),             k <= 2
    tests/fixtures/cases/typical_section_theodorsen_k6 exact Theodorsen C(k),             k <= 6

Usage (from anywhere; Python 3.11):

    python3 tools/cases/typical_section.py                             write the three directories
    tools/python/.venv/bin/python tools/cases/typical_section.py --check
                                      self-test (needs numpy, e.g. the venv of
                                      tools/python/setup.sh); writes nothing, exits 1 on a failure

Generation uses the standard library only (plain Python float/complex arithmetic, so the output
is the same byte for byte on every IEEE-754 machine); ``--check`` needs numpy (eigenvalues).

Parameter set and published reference
-------------------------------------
Hodges, D.H. & Pierce, G.A., "Introduction to Structural Dynamics and Aeroelasticity", 2nd ed.,
Cambridge University Press, 2011, chapter 5 (flutter of the typical section), the example used
throughout that chapter:

    a = -1/5      elastic axis (reference point P) aft of mid-chord, in semichords
    e = -1/10     centre of mass aft of mid-chord, in semichords  (x_theta = e - a = 1/10)
    mu = 20       mass ratio m / (rho pi b^2)
    r^2 = 6/25    (radius of gyration about P / b)^2
    sigma = 2/5   omega_h / omega_theta

Published flutter point of this example (the p method with Peters' finite-state inflow,
N = 6 states; the same numbers are the reference of AeroBeams.jl's typical-section example
"HP-1", which uses that model):

    U_F / (b omega_theta) = 2.165,   omega_F / omega_theta = 0.6545

These two numbers are quoted, not read from the printed book by this script's author. They belong
to Peters' N = 6 model, not to exact Theodorsen: ``--check`` rebuilds Peters' model (Peters,
Karunamoorthy & Cao, J. Aircraft 32(2), 1995) on this structure and gets 2.16542 and 0.654518,
which both identifies the model they belong to and confirms the structure, the signs and the
normalisation below. With the two aerodynamic models of the cases the same structure gives
(flutter determinant on the analytic Q, no tables):

    exact Theodorsen   U_F = 2.18391  omega_F = 0.648984  k_F = 0.297165   (+0.87 % / -0.84 %)
    R.T. Jones         U_F = 2.17036  omega_F = 0.644334  k_F = 0.296878   (+0.25 % / -1.55 %)

(percentages: against the published 2.165 / 0.6545). The Jones model is checked against a second
published value with the same aerodynamics: Lee, B.H.K., Jiang, L.Y. & Wong, Y.S., "Flutter of an
airfoil with a cubic restoring force", J. Fluids Struct. 13 (1999) 75-101 (also Lee, Price & Wong,
Prog. Aerosp. Sci. 35 (1999) 205-334): a_h = -1/2, x_alpha = 1/4, r_alpha = 1/2, mu = 100,
omega_bar = 0.2, Wagner function 1 - 0.165 e^(-0.0455 s) - 0.335 e^(-0.3 s) (whose transform is
Jones' C(k) above), linear flutter speed U*_L = U/(b omega_alpha) = 6.2851 (quoted as above).
``--check`` gets 6.28509: the aerodynamic matrix and its sign agree with a second source.

Model (Bisplinghoff, Ashley & Halfman, "Aeroelasticity", 1955, ch. 5-6; Hodges & Pierce ch. 5)
----------------------------------------------------------------------------------------------
Units: b = 1 (semichord), omega_theta = 1 (time in 1/omega_theta), m = 1 per unit span, so
rho = m / (mu pi b^2) = 1/(20 pi) and V is U/(b omega_theta). Generalized coordinates (not
in-vacuo modes): xi = [h/b, theta], h the plunge of P positive DOWN, theta the pitch about P
positive NOSE UP. Virtual work gives

    M = m b^2 [[1, x_theta], [x_theta, r^2]],   K = m b^2 diag(sigma^2, r^2),   C = 0,
    generalized forces  f = [-L b, M_P],  L positive up, M_P nose up about P.

Theodorsen, harmonic motion at reduced frequency k = omega b / V, p = ik:

    L   = q b [ 2 pi (p^2 h/b + p theta - a p^2 theta)
                + 4 pi C(k) (p h/b + theta + (1/2 - a) p theta) ]
    M_P = q b^2 [ 2 pi (a p^2 h/b - (1/2 - a) p theta - (1/8 + a^2) p^2 theta)
                + 4 pi (a + 1/2) C(k) (p h/b + theta + (1/2 - a) p theta) ]

with q = rho V^2 / 2, so f = q Q(ik) xi with

    Q = b^2 [[-l_h, -l_theta], [m_h, m_theta]]   (L = q b (l_h h/b + l_theta theta), ...)

This is the repository's internal sign (f = +q Q xi: [M s^2 + C s + K - q Q] xi = 0), so the
manifests say sign = "nastran". Steady check: Q(0) = [[0, -4 pi], [0, 4 pi (a + 1/2)]], the
divergence speed is r sqrt(mu / (1 + 2a)) = 2.8284.

Aerodynamic models:
  (a) Jones: C(k) = 1 - 0.165 p/(p + 0.0455) - 0.335 p/(p + 0.3). Every entry of Q is then exactly
      of Roger form A0 + A1 p + A2 p^2 + D1 p/(p + 0.0455) + D2 p/(p + 0.3); the matrices are
      written to that case's README.md and ``--check`` verifies the table against them.
  (b) Theodorsen: C(k) = H1(k) / (H1(k) + i H0(k)), H_n = J_n - i Y_n the Hankel functions of the
      second kind, C(0) = 1. J0, J1, Y0, Y1 by their power series (Abramowitz & Stegun 9.1.10,
      9.1.11), accurate to about 1e-14 for k <= 6; ``--check`` compares C(k) with Theodorsen's
      table (NACA Report 496) and with values from scipy.special.hankel2.

Files of each case: structure.op4 (MHH, KHH: real double, form 6), aero.op4 (QHH01..QHHnn:
complex double 2x2, form 1, one block per tabulated k), both ASCII with format 1P,3E23.16
(17 significant digits: every double is written exactly), full dense columns.
"""

import argparse
import math
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
OUT = os.path.join(ROOT, "tests", "fixtures", "cases")

# ---------------------------------------------------------------------------------------------
# Parameters (Hodges & Pierce, ch. 5)
# ---------------------------------------------------------------------------------------------

A = -1.0 / 5.0
E = -1.0 / 10.0
X_THETA = E - A
MU = 20.0
R2 = 6.0 / 25.0
SIGMA = 2.0 / 5.0
SIGMA2 = 4.0 / 25.0  # sigma^2, written exactly
MASS = 1.0
B = 1.0
OMEGA_THETA = 1.0
RHO = MASS / (MU * math.pi * B * B)
V_NOMINAL = 1.0

PUBLISHED = {"speed": 2.165, "omega": 0.6545}
# Flutter determinant of this structure with each model (``--check`` recomputes them).
EXACT = {
    "theodorsen": {"speed": 2.18391, "omega": 0.648984, "k": 0.297165},
    "jones": {"speed": 2.17036, "omega": 0.644334, "k": 0.296878},
    "peters6": {"speed": 2.16542, "omega": 0.654518, "k": 0.302259},
}
LEE = {"a": -0.5, "x": 0.25, "r2": 0.25, "mu": 100.0, "sigma2": 0.04, "speed": 6.2851}

JONES_PSI = (0.165, 0.335)
JONES_BETA = (0.0455, 0.3)

# Reduced frequencies: dense around the flutter k (about 0.3), up to 2 (every k = omega b / V of
# the two modes above V = 0.5); the k6 variant adds 2.5 ... 6.
K_2 = [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25, 0.275, 0.3,
       0.325, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 1.0, 1.25, 1.5, 2.0]
K_6 = K_2 + [2.5, 3.0, 3.5, 4.0, 5.0, 6.0]

CASES = [
    # (directory, aerodynamic model, k list)
    ("typical_section_jones", "jones", K_2),
    ("typical_section_theodorsen", "theodorsen", K_2),
    ("typical_section_theodorsen_k6", "theodorsen", K_6),
]

# ---------------------------------------------------------------------------------------------
# Theodorsen's function
# ---------------------------------------------------------------------------------------------

EULER_GAMMA = 0.57721566490153286061
N_SERIES = 40  # (x^2/4)^m / (m!)^2 < 1e-30 at m = 40 for x <= 6


def bessel_j0_j1_y0_y1(x):
    """J0, J1, Y0, Y1 at x > 0 by their power series (A&S 9.1.10, 9.1.11; fine for x <= 10)."""
    z = 0.25 * x * x
    j0 = j1 = s0 = s1 = 0.0
    t0 = 1.0          # (-z)^m / (m!)^2
    t1 = 0.5 * x      # (x/2) (-z)^m / (m! (m+1)!)
    h = 0.0           # harmonic number H_m
    for m in range(N_SERIES):
        if m > 0:
            t0 *= -z / (m * m)
            t1 *= -z / (m * (m + 1))
            h += 1.0 / m
        j0 += t0
        j1 += t1
        s0 += -t0 * h                                  # Y0: -sum (-z)^m H_m / (m!)^2
        s1 += t1 * (2.0 * h + 1.0 / (m + 1) - 2.0 * EULER_GAMMA)  # psi(m+1) + psi(m+2)
    lg = math.log(0.5 * x)
    y0 = (2.0 / math.pi) * ((lg + EULER_GAMMA) * j0 + s0)
    y1 = (2.0 / math.pi) * lg * j1 - 2.0 / (math.pi * x) - s1 / math.pi
    return j0, j1, y0, y1


def c_theodorsen(k):
    if k == 0.0:
        return complex(1.0, 0.0)
    j0, j1, y0, y1 = bessel_j0_j1_y0_y1(k)
    h0 = complex(j0, -y0)
    h1 = complex(j1, -y1)
    return h1 / (h1 + 1j * h0)


def c_jones(k):
    p = complex(0.0, k)
    return 1.0 - JONES_PSI[0] * p / (p + JONES_BETA[0]) - JONES_PSI[1] * p / (p + JONES_BETA[1])


C_FUNCTIONS = {"theodorsen": c_theodorsen, "jones": c_jones}

# ---------------------------------------------------------------------------------------------
# Structure and generalized aerodynamic forces
# ---------------------------------------------------------------------------------------------


def structure(x=X_THETA, r2=R2, sigma2=SIGMA2, m=MASS):
    mm = [[m * B * B, m * x * B * B], [m * x * B * B, m * r2 * B * B]]
    kk = [[m * B * B * sigma2 * OMEGA_THETA ** 2, 0.0], [0.0, m * r2 * B * B * OMEGA_THETA ** 2]]
    return mm, kk


def q_matrix(k, cfun, a=A):
    """Q(ik) (2x2, internal sign f = +q Q xi, xi = [h/b, theta]), b = 1."""
    c = cfun(k)
    p = complex(0.0, k)
    two_pi, four_pi = 2.0 * math.pi, 4.0 * math.pi
    circ_h = p                                   # C(k) multiplies p h/b + theta + (1/2 - a) p theta
    circ_t = 1.0 + (0.5 - a) * p
    l_h = two_pi * p * p + four_pi * c * circ_h
    l_t = two_pi * (p - a * p * p) + four_pi * c * circ_t
    m_h = two_pi * a * p * p + four_pi * (a + 0.5) * c * circ_h
    m_t = two_pi * (-(0.5 - a) * p - (0.125 + a * a) * p * p) + four_pi * (a + 0.5) * c * circ_t
    return [[-l_h, -l_t], [m_h, m_t]]


def jones_roger(a=A):
    """Exact Roger matrices (A0, A1, A2, D1, D2) of Q with Jones' C: Q = A0 + A1 p + A2 p^2
    + sum_j D_j p / (p + beta_j). C (c0 + c1 p) = c0 + c1 p / 2
    + sum_j psi_j (beta_j c1 - c0) p / (p + beta_j)."""
    two_pi, four_pi = 2.0 * math.pi, 4.0 * math.pi
    # non-circulatory parts: [const, p, p^2] of each entry (signs of Q applied below)
    nc = {
        "lh": (0.0, 0.0, two_pi), "lt": (0.0, two_pi, -two_pi * a),
        "mh": (0.0, 0.0, two_pi * a), "mt": (0.0, -two_pi * (0.5 - a), -two_pi * (0.125 + a * a)),
    }
    # circulatory factor (c0, c1) multiplying C(k)
    w = {"lh": (0.0, four_pi), "lt": (four_pi, four_pi * (0.5 - a))}
    w["mh"] = tuple((a + 0.5) * v for v in w["lh"])
    w["mt"] = tuple((a + 0.5) * v for v in w["lt"])
    sign = {"lh": -1.0, "lt": -1.0, "mh": 1.0, "mt": 1.0}
    pos = {"lh": (0, 0), "lt": (0, 1), "mh": (1, 0), "mt": (1, 1)}
    mats = [[[0.0, 0.0], [0.0, 0.0]] for _ in range(5)]
    for key, (i, j) in pos.items():
        c0, c1 = w[key]
        s = sign[key]
        mats[0][i][j] = s * (nc[key][0] + c0)
        mats[1][i][j] = s * (nc[key][1] + 0.5 * c1)
        mats[2][i][j] = s * nc[key][2]
        for n in range(2):
            mats[3 + n][i][j] = s * JONES_PSI[n] * (JONES_BETA[n] * c1 - c0)
    return mats


# ---------------------------------------------------------------------------------------------
# Writers
# ---------------------------------------------------------------------------------------------


def e23(x):
    return "%23.16E" % (x + 0.0)  # + 0.0: no negative zero


def op4_matrix(lines, name, mat, form, cplx):
    n = len(mat)
    lines.append("%8d%8d%8d%8d%-8s1P,3E23.16" % (n, n, form, 4 if cplx else 2, name))
    for j in range(n):
        nums = []
        for i in range(n):
            v = mat[i][j]
            nums += [complex(v).real, complex(v).imag] if cplx else [float(v)]
        lines.append("%8d%8d%8d" % (j + 1, 1, len(nums)))
        for s in range(0, len(nums), 3):
            lines.append("".join(e23(x) for x in nums[s:s + 3]))
    lines.append("%8d%8d%8d" % (n + 1, 1, 1))
    lines.append(e23(1.0))


def structure_op4():
    mm, kk = structure()
    lines = []
    op4_matrix(lines, "MHH", mm, 6, False)
    op4_matrix(lines, "KHH", kk, 6, False)
    return "\n".join(lines) + "\n"


def qhh_names(ks):
    return ["QHH%02d" % (i + 1) for i in range(len(ks))]


def aero_op4(model, ks):
    lines = []
    for name, k in zip(qhh_names(ks), ks):
        op4_matrix(lines, name, q_matrix(k, C_FUNCTIONS[model]), 1, True)
    return "\n".join(lines) + "\n"


def toml_list(vals, per_line, fmt):
    rows = [", ".join(fmt(v) for v in vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    return "[\n    " + ",\n    ".join(rows) + ",\n]"


MODEL_TEXT = {
    "jones": "R.T. Jones' approximation of Theodorsen's function, "
             "C(k) = 1 - 0.165 ik/(ik + 0.0455) - 0.335 ik/(ik + 0.3)",
    "theodorsen": "exact Theodorsen function C(k) = H1(k) / (H1(k) + i H0(k)) (Hankel functions "
                  "of the second kind)",
}


def manifest(dirname, model, ks):
    mm, kk = structure()
    f_h = SIGMA * OMEGA_THETA / (2.0 * math.pi)
    f_t = OMEGA_THETA / (2.0 * math.pi)
    return f"""\
# Generated by tools/cases/typical_section.py (do not edit; rerun the script). See README.md.
[model]
name = "{dirname}"
description = "2-DOF pitch-plunge flat-plate typical section, incompressible, {model} C(k), k <= {ks[-1]:g} (Hodges & Pierce ch. 5 parameters: a = -1/5, e = -1/10, mu = 20, r^2 = 6/25, sigma = 2/5)"
units = "nondimensional: semichord b = 1, pitch frequency omega_theta = 1 (time in 1/omega_theta), mass m = 1 per unit span; V is U/(b omega_theta)"
generator = "tools/cases/typical_section.py"
note = "elastic-only: the two generalized coordinates are h/b (plunge of the elastic axis, positive down) and theta (pitch about the elastic axis, nose up), not in-vacuo modes; g = 0 because no rigid-body mode needs gravity"

[flight_condition]
V = {V_NOMINAL!r}
rho = {RHO!r}
mach = 0.0
g = 0.0
alpha0_deg = 0.0
theta0_deg = 0.0
note = "rho = m / (mu pi b^2) with mu = 20; V = 1 is a nominal (stable) point, flutter sweeps vary V (published flutter U/(b omega_theta) = 2.165)"

[reference]
c_ref = 2.0
b_ref_semichord = 1.0
note = "k = omega b / V on the semichord b = 1"

[structure]
file = "structure.op4"
matrices = ["MHH", "KHH"]
n_modes = 2
n_rigid = 0
n_elastic = 2
note = "MHH = m b^2 [[1, x_theta], [x_theta, r^2]], KHH = m b^2 diag(sigma^2, r^2) omega_theta^2, x_theta = e - a = 1/10; no damping"

[aero]
method = "{MODEL_TEXT[model]}; flat-plate Theodorsen lift and moment about the elastic axis (Bisplinghoff-Ashley-Halfman, Hodges & Pierce ch. 5)"
file = "aero.op4"
sign = "nastran"
sign_note = "generalized aerodynamic force f = +q Q xi on xi = [h/b, theta] (f = [-L b, M_ea]), [M s^2 + K - q Q] xi = 0"
mach = 0.0
k_definition = "k = omega * b_ref_semichord / V"
k = {toml_list(ks, 8, repr)}
qhh_names = {toml_list(qhh_names(ks), 8, lambda s: '"' + s + '"')}

[[modes]]
index = 1
name = "h"
kind = "elastic"
freq_hz = {f_h!r}
description = "plunge h/b of the elastic axis, positive down (uncoupled frequency sigma omega_theta / 2 pi)"
generalized_mass = {mm[0][0]!r}
generalized_stiffness = {kk[0][0]!r}

[[modes]]
index = 2
name = "theta"
kind = "elastic"
freq_hz = {f_t!r}
description = "pitch about the elastic axis, nose up (uncoupled frequency omega_theta / 2 pi)"
generalized_mass = {mm[1][1]!r}
generalized_stiffness = {kk[1][1]!r}
"""


def fmt_matrix(m):
    def z(v):
        v = complex(v) + 0.0  # no negative zero
        return "%.10g" % v.real if v.imag == 0.0 else "%.10g%+.10gi" % (v.real, v.imag)
    return "[[%s, %s], [%s, %s]]" % (z(m[0][0]), z(m[0][1]), z(m[1][0]), z(m[1][1]))


def readme(dirname, model, ks):
    ex = EXACT[model]
    dv = 100.0 * (ex["speed"] / PUBLISHED["speed"] - 1.0)
    dw = 100.0 * (ex["omega"] / PUBLISHED["omega"] - 1.0)
    roger = ""
    if model == "jones":
        names = ["A0", "A1", "A2", "D1 (lag 0.0455)", "D2 (lag 0.3)"]
        rows = "\n".join("| %s | `%s` |" % (n, fmt_matrix(m)) for n, m in zip(names, jones_roger()))
        roger = f"""
## Exact Roger form

With Jones' C(k) every entry of Q is exactly Q(p) = A0 + A1 p + A2 p² + D1 p/(p + 0.0455) +
D2 p/(p + 0.3), p = ik (the generator's `--check` verifies the table against these to 1e-13):

| matrix | value (rows h/b, theta; columns h/b, theta) |
|---|---|
{rows}

A Roger fit with the two lags 0.0455 and 0.3 should recover these matrices to rounding.
"""
    return f"""\
# {dirname}

Generated by `tools/cases/typical_section.py` (rerun it rather than editing these files;
`python3 tools/cases/typical_section.py --check` is its self-test). The classical 2-DOF
pitch–plunge flat-plate typical section in incompressible flow, nondimensional, elastic-only,
with {MODEL_TEXT[model]}, tabulated at {len(ks)} reduced frequencies k = 0 … {ks[-1]:g}.

## Parameters (Hodges & Pierce, *Introduction to Structural Dynamics and Aeroelasticity*, 2nd ed., 2011, ch. 5)

| symbol | value | meaning |
|---|---|---|
| a | −1/5 | elastic axis aft of mid-chord (semichords) |
| e | −1/10 | centre of mass aft of mid-chord (semichords); x_θ = e − a = 1/10 |
| μ | 20 | mass ratio m/(ρπb²) |
| r² | 6/25 | (radius of gyration about the elastic axis / b)² |
| σ | 2/5 | ω_h/ω_θ |

Units: b = 1, ω_θ = 1, m = 1 per unit span, so ρ = 1/(20π) = {RHO!r} and speeds are
U/(bω_θ); frequencies in the flutter output are ω/(2π) in these units (ω/ω_θ = 2π·f).

## Files

| file | content |
|---|---|
| `manifest.toml` | the case: `g = 0` (no rigid-body modes), Mach 0, `sign = "nastran"` |
| `structure.op4` | ASCII OP4, `1P,3E23.16`: MHH = [[1, 0.1], [0.1, 0.24]], KHH = diag(0.16, 0.24) |
| `aero.op4` | ASCII OP4, `1P,3E23.16`: QHH01 … QHH{len(ks):02d}, complex 2×2, one block per k of `[aero] k` |

Generalized coordinates ξ = [h/b, θ] (h: plunge of the elastic axis, positive down; θ: pitch
about it, nose up) — the physical coordinates, not in-vacuo modes, so MHH is not diagonal and the
`freq_hz` of `[[modes]]` are the uncoupled frequencies σω_θ and ω_θ. Generalized aerodynamic
force f = +q Q(ik) ξ with f = [−L b, M_ea] (NASTRAN sign, the repository's internal one),
q = ρV²/2, k = ωb/V:

    L    = q b [ 2π(p² h/b + p θ − a p² θ) + 4π C(k) (p h/b + θ + (1/2 − a) p θ) ]
    M_ea = q b² [ 2π(a p² h/b − (1/2 − a) p θ − (1/8 + a²) p² θ)
                  + 4π (a + 1/2) C(k) (p h/b + θ + (1/2 − a) p θ) ],        p = ik

Q(0) = [[0, −4π], [0, 4π(a + 1/2)]]: divergence at U_D/(bω_θ) = r √(μ/(1 + 2a)) = 2.8284.
{roger}
## Flutter: published and computed

| | U_F/(bω_θ) | ω_F/ω_θ | k_F |
|---|---|---|---|
| published for this example (p method, Peters' finite-state inflow, N = 6)¹ | 2.165 | 0.6545 | – |
| generator `--check`: Peters N = 6 on this structure (flutter determinant) | {EXACT['peters6']['speed']} | {EXACT['peters6']['omega']} | {EXACT['peters6']['k']} |
| generator `--check`: **this case's aerodynamics** (determinant on the analytic Q) | **{ex['speed']}** | **{ex['omega']}** | {ex['k']} |
| difference of this case from the published values | {dv:+.2f} % | {dw:+.2f} % | |

¹ Hodges & Pierce's example, as quoted (also the reference of AeroBeams.jl's "HP-1" typical
section); not checked against the printed book. The numbers belong to Peters' N = 6 inflow model,
not to exact Theodorsen: the generator reproduces both with that model on this structure, which
checks the structure, the signs and the normalisation. This case's
own aerodynamics give the bold line: a p-k on the tabulated Q (`aeroplant flutter --method pk`)
must reproduce it up to the table's piecewise-linear interpolation in k and the sweep's
interpolation in V (the Rust test `tests/it/typical_section.rs` asserts both). The Jones model alone
is also checked against Lee, Jiang & Wong (J. Fluids Struct. 13, 1999), U* = 6.2851 for their
parameter set (the generator gets 6.28509).

    aeroplant analyze tests/fixtures/cases/{dirname} --scenario aeroelastic
    aeroplant flutter tests/fixtures/cases/{dirname} --speeds 0.5:4:71 --method pk
"""


def outputs():
    """{relative path: text} of every generated file."""
    files = {}
    struct = structure_op4()
    for dirname, model, ks in CASES:
        files[os.path.join(dirname, "manifest.toml")] = manifest(dirname, model, ks)
        files[os.path.join(dirname, "structure.op4")] = struct
        files[os.path.join(dirname, "aero.op4")] = aero_op4(model, ks)
        files[os.path.join(dirname, "README.md")] = readme(dirname, model, ks)
    return files


def write_all(out_dir):
    for rel, text in outputs().items():
        path = os.path.join(out_dir, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)


# ---------------------------------------------------------------------------------------------
# Self-test
# ---------------------------------------------------------------------------------------------


def read_op4_ascii(path):
    """Minimal independent reader of the files written above: {name: dense matrix (lists)}."""
    with open(path, encoding="ascii") as f:
        lines = f.read().splitlines()
    mats, i = {}, 0
    while i < len(lines):
        head = lines[i]
        ncol, nrow, _form, tcode = (int(head[8 * n:8 * n + 8]) for n in range(4))
        name = head[32:40].strip()
        cplx = tcode in (3, 4)
        m = [[0.0] * ncol for _ in range(nrow)]
        i += 1
        while True:
            icol, irow, nw = (int(lines[i][8 * n:8 * n + 8]) for n in range(3))
            i += 1
            nums = []
            while len(nums) < nw:
                ln = lines[i]
                nums += [float(ln[23 * s:23 * s + 23]) for s in range(len(ln) // 23)]
                i += 1
            if icol > ncol:
                break
            vals = [complex(nums[2 * r], nums[2 * r + 1]) for r in range(nw // 2)] if cplx else nums
            for r, v in enumerate(vals):
                m[irow - 1 + r][icol - 1] = v
        mats[name] = m
    return mats


def read_manifest(path):
    import tomllib
    with open(path, "rb") as f:
        return tomllib.load(f)


def neutral_points(mm, kk, rho, qfun, k_lo=1e-3, k_hi=2.0, n=2000, b=B):
    """Flutter determinant det[K - V^2 (k^2/b^2 M + rho/2 Q(ik))] = 0 for any number of modes
    (also used by goland_wing.py): at each k the eigenvalues of K^-1 (k^2/b^2 M + rho/2 Q) are
    1/V^2; a real positive one is a neutral point. Branches are followed in k by the
    nearest-eigenvalue assignment (over all permutations: fine for a handful of modes).
    Returns [(V, omega, k, branch index)] sorted by V."""
    import itertools
    import numpy as np
    kinv = np.linalg.inv(np.array(kk, dtype=float))
    mm = np.array(mm, dtype=float)
    nm = len(mm)

    def eigs(k):
        return np.linalg.eigvals(kinv @ (k * k / b ** 2 * mm + 0.5 * rho * np.array(qfun(k), dtype=complex)))

    ks = np.geomspace(k_lo, k_hi, n)
    tracks = [list(np.sort_complex(eigs(ks[0])))]
    perms = list(itertools.permutations(range(nm)))
    for k in ks[1:]:
        ev, last = eigs(k), tracks[-1]
        best = min(perms, key=lambda pm: sum(abs(ev[pm[j]] - last[j]) for j in range(nm)))
        tracks.append([ev[best[j]] for j in range(nm)])
    out = []
    for j in range(nm):
        for i in range(len(ks) - 1):
            t0, t1 = tracks[i][j], tracks[i + 1][j]
            if t0.imag * t1.imag < 0 and t0.real > 0:
                lo, hi, ref = ks[i], ks[i + 1], t0

                def nearest(k, ref):
                    ev = eigs(k)
                    return ev[np.argmin(abs(ev - ref))]

                f_lo = nearest(lo, ref).imag
                for _ in range(80):
                    mid = 0.5 * (lo + hi)
                    lam = nearest(mid, ref)
                    if lam.imag * f_lo > 0:
                        lo, f_lo = mid, lam.imag
                    else:
                        hi = mid
                    ref = lam
                k = 0.5 * (lo + hi)
                v = 1.0 / math.sqrt(nearest(k, ref).real)
                out.append((v, k * v / b, k, j))
    return sorted(out)


def flutter_point(qfun, x=X_THETA, r2=R2, sigma2=SIGMA2, mu=MU, k_hi=2.0):
    mm, kk = structure(x, r2, sigma2)
    rho = MASS / (mu * math.pi * B * B)
    pts = neutral_points(mm, kk, rho, qfun, k_hi=k_hi)
    if not pts:
        raise SystemExit("check: no flutter point found")
    return pts[0][:3]


def peters_c(n_states):
    """Peters' finite-state inflow (Peters, Karunamoorthy & Cao 1995) as an equivalent C(k)."""
    import numpy as np
    N = n_states
    dd = np.zeros((N, N))
    for i in range(1, N + 1):
        if i + 1 <= N:
            dd[i, i - 1] = 1.0 / (2 * (i + 1))       # n = m + 1
        if i >= 2:
            dd[i - 2, i - 1] = -1.0 / (2 * (i - 1))  # n = m - 1
    bv = np.array([(-1.0) ** (n - 1) * math.factorial(N + n - 1) / math.factorial(N - n - 1)
                   / math.factorial(n) ** 2 if n < N else (-1.0) ** (n + 1) for n in range(1, N + 1)])
    cv = np.array([2.0 / n for n in range(1, N + 1)])
    dv = np.zeros(N)
    dv[0] = 0.5
    aa = dd + np.outer(dv, bv) + np.outer(cv, dv) + 0.5 * np.outer(cv, bv)

    def c(k):
        return 1.0 - 0.5j * k * (bv @ np.linalg.solve(1j * k * aa + np.eye(N), cv))
    return c


def interp_table(ks, qs):
    """Q(ik) of a table as aeroplant's p-k interpolates it (src/analysis/flutter.rs): linear in k,
    Re and Im separately; constant above k_max. Any matrix size (also used by goland_wing.py)."""
    def q(k):
        if k >= ks[-1]:
            return qs[-1]
        i = max(0, min(len(ks) - 2, next(n for n in range(len(ks)) if ks[n] > k) - 1))
        t = (k - ks[i]) / (ks[i + 1] - ks[i])
        return [[a + t * (c - a) for a, c in zip(ra, rc)] for ra, rc in zip(qs[i], qs[i + 1])]
    return q


class Checks:
    """The --check bookkeeping of the case generators (also goland_wing.py): one line per check,
    the failures collected, one verdict at the end."""

    def __init__(self, width=66, rel_fmt="%.1g"):
        self.failures, self.width, self.rel_fmt = [], width, rel_fmt

    def report(self, what, ok, text):
        print("  %-*s %s%s" % (self.width, what, text, "" if ok else "  FAIL"))
        if not ok:
            self.failures.append(what)

    def expect(self, what, got, want, rel):
        self.report(what, abs(got - want) <= rel * abs(want),
                    ("%.6f  (want %.6f within " + self.rel_fmt + " relative)") % (got, want, rel))

    def expect_abs(self, what, got, want, tol):
        self.report(what, abs(got - want) <= tol, "%.6f  (want %.6f within %.1g)" % (got, want, tol))

    def expect_le(self, what, got, bound):
        self.report(what, got <= bound, "%.3g  (want <= %.1g)" % (got, bound))

    def files_match(self, outputs, out_dir):
        """Every generated file (rel path -> text) byte for byte equal to the one under out_dir."""
        for rel, text in outputs.items():
            committed = os.path.join(out_dir, rel)
            same = os.path.isfile(committed) and open(committed, "rb").read() == text.encode("utf-8")
            print("  %-64s %s" % (rel, "identical to the committed file" if same else "DIFFERS  FAIL"))
            if not same:
                self.failures.append(rel + " differs (rerun the generator)")

    def verdict(self):
        if self.failures:
            print("%d check(s) failed: %s" % (len(self.failures), "; ".join(self.failures)))
            return 1
        print("all checks passed")
        return 0


def check():
    try:
        import numpy as np
    except ImportError:
        print("--check needs numpy: bash tools/python/setup.sh, then "
              "tools/python/.venv/bin/python tools/cases/typical_section.py --check", file=sys.stderr)
        return 2
    chk = Checks()
    expect, expect_abs, expect_le = chk.expect, chk.expect_abs, chk.expect_le

    print("Theodorsen's function")
    # scipy.special.hankel2 (scipy 1.17.1), H1 / (H1 + i H0) at these k:
    ref = {0.05: (0.9090089974773357, -0.13064438969385622), 0.3: (0.6649711295372488, -0.17931913059736623),
           1.0: (0.539434871077794, -0.10027290286410774), 6.0: (0.5016846342180972, -0.02059545917884105)}
    for k, (re, im) in ref.items():
        c = c_theodorsen(k)
        expect("C(%g) real part vs scipy" % k, c.real, re, 1e-12)
        expect("C(%g) imaginary part vs scipy" % k, c.imag, im, 1e-12)
    # the classic 4-digit tables of F + iG = C(k) (Theodorsen, NACA Report 496)
    for k, f, g in [(0.1, 0.8319, -0.1723), (0.5, 0.5979, -0.1507), (1.0, 0.5394, -0.1003)]:
        c = c_theodorsen(k)
        expect_abs("F(%g) vs the 4-digit table" % k, c.real, f, 5e-5)
        expect_abs("G(%g) vs the 4-digit table" % k, c.imag, g, 5e-5)

    print("Flutter determinant (analytic Q)")
    lee = flutter_point(lambda k: q_matrix(k, c_jones, LEE["a"]), LEE["x"], LEE["r2"], LEE["sigma2"],
                        LEE["mu"])
    expect("Lee, Jiang & Wong 1999 set, Jones: U* (published 6.2851)", lee[0], LEE["speed"], 2e-5)
    p6 = flutter_point(lambda k: q_matrix(k, peters_c(6)))
    expect("H&P set, Peters N = 6: U_F (published 2.165)", p6[0], PUBLISHED["speed"], 3e-4)
    expect("H&P set, Peters N = 6: omega_F (published 0.6545)", p6[1], PUBLISHED["omega"], 1e-4)
    for key, value in (("speed", p6[0]), ("omega", p6[1]), ("k", p6[2])):
        expect("H&P set, Peters N = 6: %s (constant in the generator)" % key, value, EXACT["peters6"][key], 5e-6)
    for model in ("theodorsen", "jones"):
        v, w, k = flutter_point(lambda k, m=model: q_matrix(k, C_FUNCTIONS[m]))
        for key, value in (("speed", v), ("omega", w), ("k", k)):
            expect("H&P set, %s: %s (constant in the generator)" % (model, key), value, EXACT[model][key], 5e-6)
        expect("H&P set, %s: U_F within 1 %% of published 2.165" % model, v, PUBLISHED["speed"], 1e-2)
        expect("H&P set, %s: omega_F within %s of published 0.6545" % (model, "1 %" if model == "theodorsen" else "2 %"),
               w, PUBLISHED["omega"], 1e-2 if model == "theodorsen" else 2e-2)

    print("Generated files")
    with tempfile.TemporaryDirectory() as tmp:
        write_all(tmp)
        chk.files_match(outputs(), OUT)
        roger = np.array(jones_roger(), dtype=complex)
        for dirname, model, ks in CASES:
            d = os.path.join(tmp, dirname)
            man = read_manifest(os.path.join(d, "manifest.toml"))
            st = read_op4_ascii(os.path.join(d, "structure.op4"))
            ae = read_op4_ascii(os.path.join(d, "aero.op4"))
            assert man["aero"]["k"] == ks and man["flight_condition"]["g"] == 0.0
            mm, kk = st["MHH"], st["KHH"]
            qs = [ae[nm] for nm in man["aero"]["qhh_names"]]
            err = max(abs(qs[i][r][c] - q_matrix(k, C_FUNCTIONS[model])[r][c])
                      for i, k in enumerate(ks) for r in range(2) for c in range(2))
            expect_le("%s: max |Q read back - Q(k)|" % dirname, err, 0.0)
            if model == "jones":
                dev = 0.0
                for k, qk in zip(ks, qs):
                    p = 1j * k
                    qr = roger[0] + roger[1] * p + roger[2] * p * p + roger[3] * p / (p + JONES_BETA[0]) \
                        + roger[4] * p / (p + JONES_BETA[1])
                    dev = max(dev, float(np.max(np.abs(qr - np.array(qk)))))
                expect_le("%s: max |table - exact Roger form|" % dirname, dev, 1e-13)
            # p-k on the table = flutter determinant on the interpolated table (at Re lambda = 0
            # the p-k matrix is the determinant), aeroplant's interpolation
            rho = man["flight_condition"]["rho"]
            v, w, k, _ = neutral_points(mm, kk, rho, interp_table(ks, qs), k_hi=ks[-1])[0]
            ex = EXACT[model]
            print("  %s: table p-k flutter U = %.5f, omega = %.5f, k = %.5f" % (dirname, v, w, k))
            expect("%s: table U_F vs analytic (interpolation error)" % dirname, v, ex["speed"], 1e-4)
            expect("%s: table omega_F vs analytic (interpolation error)" % dirname, w, ex["omega"], 1e-4)
    return chk.verdict()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="self-test (needs numpy); writes nothing")
    args = ap.parse_args()
    if args.check:
        sys.exit(check())
    write_all(OUT)
    for dirname, _, _ in CASES:
        print("wrote", os.path.relpath(os.path.join(OUT, dirname), ROOT))


if __name__ == "__main__":
    main()
