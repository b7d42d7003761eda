#!/usr/bin/env python3
"""Goland wing (uniform cantilever, strip theory with Theodorsen's function): a case for aeroplant.

Writes, in the repository's case format (manifest.toml + ASCII OP4 structure.op4 / aero.op4 +
README.md, as tools/cases/typical_section.py writes them), the classical flutter benchmark

    tests/fixtures/cases/goland_wing    4 elastic modes, SI units, incompressible, k = 0 ... 10

Usage (from anywhere; Python 3.11):

    python3 tools/cases/goland_wing.py                    write the case directory
    tools/python/.venv/bin/python tools/cases/goland_wing.py --check
                                      self-test (needs numpy); writes nothing, exits 1 on a failure

Generation uses the standard library only (plain float/complex arithmetic; Theodorsen's C(k), the
OP4 writer and the TOML list formatting are those of typical_section.py, imported from it), so the
output is the same byte for byte wherever that one's is; ``--check`` needs numpy.

Data and published reference
----------------------------
Goland, M., "The flutter of a uniform cantilever wing", J. Applied Mechanics 12(4), 1945,
A197-A208, the wing used ever since as a flutter benchmark (in SI units as usually quoted):

    semi-span L = 20 ft = 6.096 m, chord c = 6 ft = 1.8288 m (semichord b = 0.9144 m)
    elastic axis at 33 % chord from the leading edge:  a = (0.33 - 0.5) c / b = -0.34
    centre of gravity at 43 % chord:  d = 0.10 c = 0.18288 m aft of the elastic axis,
                                      x_theta = d / b = 0.2
    mass m = 35.71 kg/m, EI = 9.77e6 N m^2, GJ = 0.987e6 N m^2, rho = 1.225 kg/m^3
    mass moment of inertia I = 8.64 kg m (kg m^2 per m of span), taken about the ELASTIC AXIS

The inertia is quoted in the literature as "about the c.g." or "about 50 % chord" as often as
"about the elastic axis"; it is used here about the elastic axis because that is what Goland's
numbers are: a radius of gyration of 25 % chord about the c.g. gives I_cg = m (0.25 c)^2 =
7.46 kg m and I_ea = I_cg + m d^2 = 8.66 kg m (1.943 slug ft^2/ft is 8.64 kg m), and only
I_ea = 8.64 gives the classical uncoupled torsion frequency of 87 rad/s and the published
flutter point (``--check`` prints the flutter point with the other readings, which misses it by
3-7 % in speed).

Published flutter point (Goland's exact solution, as quoted; not read from the original paper by
this script's author): V_F = 137.2 m/s (450 ft/s), omega_F = 70.7 rad/s (11.25 Hz). Modal strip
theory with Theodorsen aerodynamics in later papers gives 135.6-137 m/s and 69.7-70.7 rad/s.

Structure: Rayleigh-Ritz on the uncoupled cantilever modes
-----------------------------------------------------------
Plunge h(y, t) of the elastic axis (positive DOWN, as in the typical section) and twist theta(y, t)
about it (nose up), y from the root (clamped) to the tip (free):

    h = sum_i phi_i(y) q_Bi,       phi_i = [cosh z - cos z - s_i (sinh z - sin z)] / 2,
                                   z = beta_i y / L,  s_i = (cosh beta_i + cos beta_i)
                                                            / (sinh beta_i + sin beta_i),
                                   1 + cos beta_i cosh beta_i = 0 (beta_1 = 1.8751, beta_2 = 4.6941)
    theta = sum_j psi_j(y) q_Tj,   psi_j = sin((2j - 1) pi y / (2 L))

(the exact uncoupled cantilever bending and torsion modes, both normalised to |tip value| = 1:
phi_i(L) = psi_i(L) = (-1)^(i+1); q_B in m, q_T in rad). Kinetic energy per unit span
T = 1/2 [m hdot^2 + 2 m d hdot thetadot + I_ea thetadot^2] (c.g. aft of the elastic axis), strain
energy U = 1/2 [EI h''^2 + GJ theta'^2]:

    M_BiBj = m int phi_i phi_j = m L/4 delta_ij       K_BiBi = EI beta_i^4 / L^3 / 4
    M_TiTj = I_ea int psi_i psi_j = I_ea L/2 delta_ij  K_TjTj = GJ ((2j - 1) pi / 2L)^2 L / 2
    M_BiTj = m d int phi_i psi_j                       (the only coupling; K is diagonal)

The two diagonal blocks are exact (orthogonality of the beam functions and of the sines); the
coupling integrals are Gauss-Legendre quadrature (N_GAUSS points, exact to rounding for these
smooth integrands). Modes are ordered by uncoupled frequency, B1, T1, T2, B2, so
``--elastic 2`` keeps the classical two-mode (B1, T1) Goland model.

Aerodynamics: strip theory, Theodorsen (incompressible, no tip correction)
-------------------------------------------------------------------------
At each strip, with q = rho V^2 / 2, k = omega b / V, p = ik, C(k) Theodorsen's function
(Theodorsen, NACA Report 496, 1935; Bisplinghoff, Ashley & Halfman, "Aeroelasticity", 1955, ch. 5),
lift L' positive up and moment M' about the elastic axis nose up, per unit span:

    L'   = q b [ 2 pi (p^2 h/b + p theta - a p^2 theta)
                 + 4 pi C(k) (p h/b + theta + (1/2 - a) p theta) ]
    M'   = q b^2 [ 2 pi (a p^2 h/b - (1/2 - a) p theta - (1/8 + a^2) p^2 theta)
                   + 4 pi (a + 1/2) C(k) (p h/b + theta + (1/2 - a) p theta) ]

so [-L' b, M'] = q S(k) [h/b, theta] with the typical section's 2x2 strip matrix
S = b^2 [[-l_h, -l_theta], [m_h, m_theta]] (typical_section.q_matrix, here with a = -0.34 and
b = 0.9144 m). With T_i(y) = [phi_i / b, 0] for a bending mode and [0, psi_i] for a torsion mode
(so [h/b, theta] = sum_j T_j q_j, and the virtual work of the strip is [-L' b, M'] . T_i dq_i),

    Q_ij(ik) = int_0^L T_i(y)^T S(k) T_j(y) dy          (Gauss-Legendre, N_GAUSS stations)

and f = +q Q(ik) xi: [M s^2 + K - q Q] xi = 0, the repository's internal (NASTRAN) sign, so the
manifest says sign = "nastran" exactly as the typical section's. Q(0) = the steady strip theory
(C(0) = 1, p = 0): Q(0)_TT = 4 pi (a + 1/2) b^2 L/2 delta, the torsional divergence speed
V_D = sqrt(2 q_D / rho), q_D = GJ (pi/2L)^2 / (4 pi (a + 1/2) b^2) = 252.3 m/s (the sine is the
exact divergence mode of strip theory, so the Ritz model has it exactly).

Files: structure.op4 (MHH, KHH: real double 4x4, form 6), aero.op4 (QHH01..QHHnn: complex double
4x4, form 1, one block per tabulated k), both ASCII, 1P,3E23.16, full dense columns.
"""

import argparse
import math
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
OUT = os.path.join(ROOT, "tests", "fixtures", "cases")
DIRNAME = "goland_wing"

sys.path.insert(0, HERE)
import typical_section as ts  # noqa: E402  (C(k), OP4 writer, TOML lists, OP4 reader)

# ---------------------------------------------------------------------------------------------
# Goland 1945 data (SI)
# ---------------------------------------------------------------------------------------------

SEMISPAN = 6.096            # L, m (20 ft)
CHORD = 1.8288              # c, m (6 ft)
B = CHORD / 2.0             # semichord b, m
A = (0.33 - 0.5) * CHORD / B  # elastic axis at 33 % chord, in semichords aft of mid-chord: -0.34
D_CG = (0.43 - 0.33) * CHORD  # c.g. aft of the elastic axis, m
X_THETA = D_CG / B          # 0.2
MASS = 35.71                # kg/m
I_EA = 8.64                 # kg m^2/m about the elastic axis (see the docstring)
EI = 9.77e6                 # N m^2
GJ = 0.987e6                # N m^2
RHO = 1.225                 # kg/m^3
V_NOMINAL = 100.0           # m/s, a stable point below flutter

PUBLISHED = {"speed": 137.2, "omega": 70.7}
# Flutter determinant of this Ritz model on the analytic Q (``--check`` recomputes them).
EXACT = {"speed": 136.9496, "omega": 70.0176, "k": 0.467501}
# Coupled in-vacuo frequencies of MHH, KHH, rad/s (``--check`` recomputes them).
COUPLED = [48.152, 95.703, 244.048, 355.264]

N_GAUSS = 24

# Modes by uncoupled frequency: (name, family, index within the family)
MODES = [("B1", "bending", 1), ("T1", "torsion", 1), ("T2", "torsion", 2), ("B2", "bending", 2)]

# Reduced frequencies k = omega b / V: dense at low k and around the flutter k (about 0.47), up to
# 3 (every mode's k above V = 110 m/s; beyond the table the p-k holds Q constant).
K_TABLE = [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.125, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5,
           0.55, 0.6, 0.7, 0.8, 0.9, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]

# ---------------------------------------------------------------------------------------------
# Mode shapes and quadrature (standard library)
# ---------------------------------------------------------------------------------------------


def beta_root(i):
    """i-th root of 1 + cos x cosh x = 0 (cantilever bending), by bisection near (2i - 1) pi/2."""
    lo, hi = (i - 0.5) * math.pi - 0.4, (i - 0.5) * math.pi + 0.4

    def f(x):
        return 1.0 + math.cos(x) * math.cosh(x)

    f_lo = f(lo)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        f_mid = f(mid)
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


BETA = {i: beta_root(i) for i in (1, 2)}


def phi(i, y, deriv=0):
    """Cantilever bending mode i (tip value (-1)^(i+1)) or its 2nd derivative (deriv = 2)."""
    bl = BETA[i]
    s = (math.cosh(bl) + math.cos(bl)) / (math.sinh(bl) + math.sin(bl))
    z = bl * y / SEMISPAN
    if deriv == 0:
        return 0.5 * (math.cosh(z) - math.cos(z) - s * (math.sinh(z) - math.sin(z)))
    if deriv == 2:
        return 0.5 * (bl / SEMISPAN) ** 2 * (math.cosh(z) + math.cos(z) - s * (math.sinh(z) + math.sin(z)))
    raise ValueError(deriv)


def psi(j, y, deriv=0):
    """Cantilever torsion mode j, sin((2j - 1) pi y / 2L), or its 1st derivative."""
    w = (2 * j - 1) * math.pi / (2.0 * SEMISPAN)
    return math.sin(w * y) if deriv == 0 else w * math.cos(w * y)


def gauss_legendre(n):
    """Nodes and weights of n-point Gauss-Legendre quadrature on [-1, 1] (Newton on P_n)."""
    nodes, weights = [], []
    for i in range(1, n + 1):
        x = math.cos(math.pi * (i - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for m in range(2, n + 1):
                p0, p1 = p1, ((2 * m - 1) * x * p1 - (m - 1) * p0) / m
            dp = n * (x * p1 - p0) / (x * x - 1.0)
            dx = p1 / dp
            x -= dx
            if abs(dx) < 1e-16:
                break
        p0, p1 = 1.0, x
        for m in range(2, n + 1):
            p0, p1 = p1, ((2 * m - 1) * x * p1 - (m - 1) * p0) / m
        dp = n * (x * p1 - p0) / (x * x - 1.0)
        nodes.append(x)
        weights.append(2.0 / ((1.0 - x * x) * dp * dp))
    return nodes, weights


def span_stations(n=N_GAUSS):
    """[(y, weight)] of Gauss-Legendre quadrature over the span 0 ... L."""
    xs, ws = gauss_legendre(n)
    return [(0.5 * SEMISPAN * (x + 1.0), 0.5 * SEMISPAN * w) for x, w in zip(xs, ws)]


STATIONS = span_stations()


def t_vector(mode, y):
    """[h/b, theta] of a unit generalized coordinate of `mode` at span station y."""
    _, family, i = mode
    return [phi(i, y) / B, 0.0] if family == "bending" else [0.0, psi(i, y)]


def project(strip, stations=STATIONS):
    """int_0^L T_i^T S T_j dy over the MODES for a 2x2 strip matrix S (constant along the span)."""
    n = len(MODES)
    out = [[0.0] * n for _ in range(n)]
    for y, w in stations:
        t = [t_vector(md, y) for md in MODES]
        for i in range(n):
            for j in range(n):
                out[i][j] += w * sum(t[i][r] * strip[r][c] * t[j][c] for r in range(2) for c in range(2))
    return out


# ---------------------------------------------------------------------------------------------
# Structure and generalized aerodynamic forces
# ---------------------------------------------------------------------------------------------


def structure(i_ea=I_EA):
    """MHH, KHH (4x4, MODES order). Diagonal blocks exact, coupling by quadrature."""
    n = len(MODES)
    mm = [[0.0] * n for _ in range(n)]
    kk = [[0.0] * n for _ in range(n)]
    for r, (_, fam, i) in enumerate(MODES):
        if fam == "bending":
            mm[r][r] = MASS * SEMISPAN / 4.0
            kk[r][r] = EI * BETA[i] ** 4 / SEMISPAN ** 3 / 4.0
        else:
            w = (2 * i - 1) * math.pi / (2.0 * SEMISPAN)
            mm[r][r] = i_ea * SEMISPAN / 2.0
            kk[r][r] = GJ * w * w * SEMISPAN / 2.0
    # coupling m d int phi psi: the strip mass matrix on [h/b, theta] is
    # [[m b^2, m d b], [m d b, I_ea]]; only its off-diagonal term couples a bending to a torsion mode
    coupling = project([[0.0, MASS * D_CG * B], [MASS * D_CG * B, 0.0]])
    for r, (_, fr, _) in enumerate(MODES):
        for c, (_, fc, _) in enumerate(MODES):
            if fr != fc:
                mm[r][c] = coupling[r][c]
    return mm, kk


def strip_q(k, a=A):
    """Theodorsen strip matrix S(k) = b^2 [[-l_h, -l_theta], [m_h, m_theta]] on [h/b, theta]."""
    s = ts.q_matrix(k, ts.c_theodorsen, a)  # the typical section's Q for b = 1
    return [[B * B * s[r][c] for c in range(2)] for r in range(2)]


def q_matrix(k):
    """Generalized aerodynamic force matrix Q(ik) (4x4, f = +q Q xi, NASTRAN sign)."""
    return project(strip_q(k))


def uncoupled_omega():
    mm, kk = structure()
    return [math.sqrt(kk[r][r] / mm[r][r]) for r in range(len(MODES))]


def divergence_speed():
    q_d = GJ * (math.pi / (2.0 * SEMISPAN)) ** 2 / (4.0 * math.pi * (A + 0.5) * B * B)
    return math.sqrt(2.0 * q_d / RHO)


# ---------------------------------------------------------------------------------------------
# Writers
# ---------------------------------------------------------------------------------------------


def structure_op4():
    mm, kk = structure()
    lines = []
    ts.op4_matrix(lines, "MHH", mm, 6, False)
    ts.op4_matrix(lines, "KHH", kk, 6, False)
    return "\n".join(lines) + "\n"


def aero_op4(ks=K_TABLE):
    lines = []
    for name, k in zip(ts.qhh_names(ks), ks):
        ts.op4_matrix(lines, name, q_matrix(k), 1, True)
    return "\n".join(lines) + "\n"


MODE_TEXT = {
    "B1": "first cantilever bending mode (plunge of the elastic axis, positive down; coordinate = tip deflection, m)",
    "T1": "first cantilever torsion mode sin(pi y/2L) (twist about the elastic axis, nose up; coordinate = tip twist, rad)",
    "T2": "second cantilever torsion mode sin(3 pi y/2L) (tip value -1: coordinate = minus the tip twist, rad)",
    "B2": "second cantilever bending mode (tip value -1: coordinate = minus the tip deflection, m)",
}


def manifest(ks=K_TABLE):
    mm, kk = structure()
    om = uncoupled_omega()
    modes = []
    for r, (name, _, _) in enumerate(MODES):
        modes.append(f"""
[[modes]]
index = {r + 1}
name = "{name}"
kind = "elastic"
freq_hz = {om[r] / (2.0 * math.pi)!r}
description = "{MODE_TEXT[name]}; uncoupled frequency {om[r]:.2f} rad/s"
generalized_mass = {mm[r][r]!r}
generalized_stiffness = {kk[r][r]!r}
""")
    return f"""\
# Generated by tools/cases/goland_wing.py (do not edit; rerun the script). See README.md.
[model]
name = "{DIRNAME}"
description = "Goland wing (Goland 1945): uniform cantilever, semi-span 6.096 m, chord 1.8288 m, elastic axis 33 % chord, c.g. 43 % chord; 4 Rayleigh-Ritz modes (2 bending, 2 torsion), strip theory with exact Theodorsen C(k), incompressible, k <= {ks[-1]:g}"
units = "SI: m, kg, s, rad; bending coordinates in m (tip deflection), torsion coordinates in rad (tip twist)"
generator = "tools/cases/goland_wing.py"
note = "elastic-only cantilever (no rigid-body modes, so g = 0); published flutter {PUBLISHED['speed']} m/s, {PUBLISHED['omega']} rad/s"

[flight_condition]
V = {V_NOMINAL!r}
rho = {RHO!r}
mach = 0.0
g = 0.0
alpha0_deg = 0.0
theta0_deg = 0.0
note = "sea-level density; V = {V_NOMINAL:g} m/s is a nominal (stable) point, flutter sweeps vary V"

[reference]
c_ref = {CHORD!r}
b_ref_semichord = {B!r}
note = "k = omega b / V on the semichord b = 0.9144 m (uniform wing); semi-span 6.096 m"

[structure]
file = "structure.op4"
matrices = ["MHH", "KHH"]
n_modes = {len(MODES)}
n_rigid = 0
n_elastic = {len(MODES)}
elastic_mode_normalisation = "unit tip magnitude: phi_i(L) = psi_i(L) = (-1)^(i+1)"
note = "Rayleigh-Ritz on the uncoupled cantilever modes: MHH = [[m L/4 I, m d int phi psi], [sym, I_ea L/2 I]] (m = 35.71 kg/m, d = 0.18288 m c.g. aft of the elastic axis, I_ea = 8.64 kg m about the elastic axis), KHH = diag(EI beta^4/(4 L^3), GJ w^2 L/2); no damping"

[aero]
method = "2-D strip theory, exact Theodorsen function C(k) = H1(k) / (H1(k) + i H0(k)); Theodorsen lift and moment about the elastic axis (a = -0.34) per strip, integrated over the span by {N_GAUSS}-point Gauss-Legendre quadrature; no tip loss"
file = "aero.op4"
sign = "nastran"
sign_note = "generalized aerodynamic force f = +q Q xi, f_i = int (-L' phi_i) dy for bending, int M'_ea psi_i dy for torsion (h positive down), [M s^2 + K - q Q] xi = 0"
mach = 0.0
k_definition = "k = omega * b_ref_semichord / V"
k = {ts.toml_list(ks, 8, repr)}
qhh_names = {ts.toml_list(ts.qhh_names(ks), 8, lambda s: '"' + s + '"')}
""" + "".join(modes)


def fmt_row(row):
    return " | ".join("%.6g" % v for v in row)


def readme(ks=K_TABLE):
    mm, kk = structure()
    om = uncoupled_omega()
    names = [md[0] for md in MODES]
    mrows = "\n".join("| %s | %s |" % (names[r], fmt_row(mm[r])) for r in range(len(MODES)))
    modes = "\n".join("| %s | %.3f | %.4f | %.6g | %.6g |"
                      % (names[r], om[r], om[r] / (2.0 * math.pi), mm[r][r], kk[r][r])
                      for r in range(len(MODES)))
    coupled = ", ".join("%.3f" % w for w in COUPLED)
    dv = 100.0 * (EXACT["speed"] / PUBLISHED["speed"] - 1.0)
    dw = 100.0 * (EXACT["omega"] / PUBLISHED["omega"] - 1.0)
    return f"""\
# {DIRNAME}

Generated by `tools/cases/goland_wing.py` (rerun it rather than editing these files;
`tools/python/.venv/bin/python tools/cases/goland_wing.py --check` is its self-test). The Goland
wing (M. Goland, "The flutter of a uniform cantilever wing", J. Appl. Mech. 12, 1945), the
classical cantilever flutter benchmark: four Rayleigh–Ritz modes (the first two uncoupled
cantilever bending and torsion modes), 2-D strip theory with the exact Theodorsen function,
incompressible, SI units, elastic-only, tabulated at {len(ks)} reduced frequencies k = 0 … {ks[-1]:g}.

## Data (Goland 1945, SI)

| symbol | value | meaning |
|---|---|---|
| L | 6.096 m | semi-span (20 ft), clamped at the root |
| c, b | 1.8288 m, 0.9144 m | chord (6 ft), semichord (`b_ref_semichord`) |
| a | −0.34 | elastic axis at 33 % chord, in semichords aft of mid-chord |
| d, x_θ | 0.18288 m, 0.2 | c.g. at 43 % chord: aft of the elastic axis by 0.1 c |
| m | 35.71 kg/m | mass per unit span |
| I_ea | 8.64 kg m | mass moment of inertia per unit span about the elastic axis¹ |
| EI, GJ | 9.77e6 N m², 0.987e6 N m² | bending and torsional stiffness |
| ρ | 1.225 kg/m³ | air density (`g = 0`: no rigid-body modes) |

¹ Quoted in the literature also as "about the c.g." or "about mid-chord"; 8.64 kg m is
m((0.25c)² + d²) (radius of gyration 25 % chord about the c.g.) and is the value that gives
Goland's uncoupled torsion frequency (87 rad/s) and flutter point. Read as I_cg it gives
128 m/s (−6.6 %); see the generator's `--check`.

## Modes and structure

Generalized coordinates ξ = [B1, T1, T2, B2] (ordered by uncoupled frequency, so `--elastic 2`
keeps the two-mode B1/T1 model): bending h = Σ φ_i q_Bi of the elastic axis, positive down,
φ_i the exact cantilever beam functions (β₁L = 1.8751, β₂L = 4.6941); torsion θ = Σ ψ_j q_Tj
about the elastic axis, nose up, ψ_j = sin((2j − 1)πy/2L). Each shape has tip value (−1)^(i+1),
so q_B is the tip deflection (m) and q_T the tip twist (rad), up to that sign.

| mode | uncoupled ω (rad/s) | f (Hz) | generalized mass | generalized stiffness |
|---|---|---|---|---|
{modes}

Coupled in-vacuo frequencies (eigenvalues of MHH⁻¹KHH, `--check`): {coupled} rad/s (Goland's
uncoupled values: bending 49.5, torsion 87 rad/s).

KHH is diagonal; MHH couples bending and torsion through the static unbalance m d:

| MHH | {" | ".join(names)} |
|---|---|---|---|---|
{mrows}

## Aerodynamics

Per strip (q = ρV²/2, k = ωb/V, p = ik, lift L′ up, moment M′ about the elastic axis nose up):

    L′ = q b [ 2π(p² h/b + p θ − a p² θ) + 4π C(k) (p h/b + θ + (1/2 − a) p θ) ]
    M′ = q b² [ 2π(a p² h/b − (1/2 − a) p θ − (1/8 + a²) p² θ)
                + 4π (a + 1/2) C(k) (p h/b + θ + (1/2 − a) p θ) ]

integrated over the span by {N_GAUSS}-point Gauss–Legendre quadrature into
Q_ij(ik) = ∫ T_iᵀ S(k) T_j dy, T = [φ/b, 0] (bending) or [0, ψ] (torsion), S the typical section's
strip matrix (`tools/cases/typical_section.py`) with b = 0.9144 m, a = −0.34. Generalized force
f = +q Q(ik) ξ (`sign = "nastran"`), [M s² + K − q Q] ξ = 0. Q(0) is steady strip theory
(C(0) = 1); its torsional divergence speed is {divergence_speed():.1f} m/s (outside the sweep below).
No tip loss and no compressibility (Mach 0), as in Goland's and the usual modal benchmarks.

## Flutter: published and computed

| | V_F (m/s) | ω_F (rad/s) | k_F |
|---|---|---|---|
| Goland 1945 (exact solution, as quoted)² | {PUBLISHED['speed']} | {PUBLISHED['omega']} | – |
| modal strip theory with Theodorsen, later papers² | 135.6–137 | 69.7–70.7 | – |
| generator `--check`: **this case** (flutter determinant on the analytic Q) | **{EXACT['speed']}** | **{EXACT['omega']}** | {EXACT['k']} |
| difference of this case from Goland's values | {dv:+.2f} % | {dw:+.2f} % | |

² Quoted, not read from the original papers by the generator's author. The flutter mode is the
T1 branch coalescing with B1. A p-k on the tabulated Q (`aeroplant flutter --method pk`) must
reproduce the bold line up to the table's piecewise-linear interpolation in k and the sweep's
interpolation in V (`--check` evaluates the determinant on the interpolated table too).

The table reaches k = {ks[-1]:g}, as a doublet-lattice run for a flutter clearance would: the highest
mode (B2) stays inside it down to {COUPLED[-1] * B / ks[-1]:.0f} m/s, and the default fit range,
1.5 ω_max b / V_min, down to {1.5 * COUPLED[-1] * B / ks[-1]:.0f} m/s, so a sweep from 50 m/s is fitted and gated
without extrapolation. The flutter crossing itself is at k ≈ 0.47.

    aeroplant analyze tests/fixtures/cases/{DIRNAME}
    aeroplant flutter tests/fixtures/cases/{DIRNAME} --speeds 50:200:76 --method pk
    aeroplant flutter tests/fixtures/cases/{DIRNAME} --speeds 50:200:76
"""


def outputs():
    """{relative path: text} of every generated file."""
    return {
        os.path.join(DIRNAME, "manifest.toml"): manifest(),
        os.path.join(DIRNAME, "structure.op4"): structure_op4(),
        os.path.join(DIRNAME, "aero.op4"): aero_op4(),
        os.path.join(DIRNAME, "README.md"): readme(),
    }


def write_all(out_dir):
    for rel, text in outputs().items():
        path = os.path.join(out_dir, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)


# ---------------------------------------------------------------------------------------------
# Self-test (numpy)
# ---------------------------------------------------------------------------------------------


def neutral_points(mm, kk, rho, qfun):
    """The flutter determinant's neutral points (typical_section.neutral_points with this wing's
    semichord and k range): [(V, omega, k, mode name of the branch)] sorted by V."""
    return [(v, w, k, MODES[j][0]) for v, w, k, j in ts.neutral_points(mm, kk, rho, qfun, k_hi=3.0, n=1500, b=B)]


def check():
    try:
        import numpy as np
    except ImportError:
        print("--check needs numpy: bash tools/python/setup.sh, then "
              "tools/python/.venv/bin/python tools/cases/goland_wing.py --check", file=sys.stderr)
        return 2
    chk = ts.Checks(width=70, rel_fmt="%.2g")
    expect, expect_le = chk.expect, chk.expect_le

    print("Quadrature and mode shapes")
    xs, ws = gauss_legendre(N_GAUSS)
    xn, wn = np.polynomial.legendre.leggauss(N_GAUSS)
    expect_le("Gauss-Legendre nodes/weights vs numpy.leggauss", max(np.max(abs(np.array(xs[::-1]) - xn)),
                                                                     np.max(abs(np.array(ws[::-1]) - wn))), 1e-14)
    expect("beta_1 L (1.87510407)", BETA[1], 1.8751040687, 1e-10)
    expect("beta_2 L (4.69409113)", BETA[2], 4.6940911330, 1e-10)
    for i in (1, 2):
        expect("phi_%d(L) = (-1)^(i+1)" % i, phi(i, SEMISPAN), (-1.0) ** (i + 1), 1e-12)
        expect_le("|phi_%d(0)| (clamped root)" % i, abs(phi(i, 0.0)), 1e-15)
        expect_le("phi_%d''(L) (free tip, no moment)" % i, abs(phi(i, SEMISPAN, 2)) / (BETA[i] / SEMISPAN) ** 2, 1e-12)

    print("Structure (full quadrature vs the exact blocks of structure())")
    mm, kk = structure()
    fine = span_stations(64)
    mq = np.array(project([[MASS * B * B, MASS * D_CG * B], [MASS * D_CG * B, I_EA]], fine))
    kq = np.zeros((len(MODES), len(MODES)))  # strain energy: EI phi_i'' phi_j'', GJ psi_i' psi_j'
    for r, (_, fr, i) in enumerate(MODES):
        for c, (_, fc, j) in enumerate(MODES):
            if fr == fc == "bending":
                kq[r, c] = sum(w * EI * phi(i, y, 2) * phi(j, y, 2) for y, w in fine)
            elif fr == fc == "torsion":
                kq[r, c] = sum(w * GJ * psi(i, y, 1) * psi(j, y, 1) for y, w in fine)
    expect_le("max |M(64-pt quadrature) - MHH| / max MHH", float(np.max(abs(mq - np.array(mm)))) / np.max(mm), 1e-13)
    expect_le("max |K(64-pt quadrature) - KHH| / max KHH", float(np.max(abs(kq - np.array(kk)))) / np.max(kk), 1e-12)
    om = uncoupled_omega()
    print("  uncoupled omega (rad/s): " + ", ".join("%s %.3f" % (md[0], w) for md, w in zip(MODES, om)))
    coupled = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(mm, kk)).real))
    print("  coupled in-vacuo omega (rad/s): " + ", ".join("%.3f" % w for w in coupled))
    for n, (got, want) in enumerate(zip(coupled, COUPLED)):
        expect("coupled in-vacuo omega %d (constant in the generator)" % (n + 1), got, want, 1e-5)
    expect("uncoupled B1 vs Goland's 49.5 rad/s", om[0], 49.5, 2e-3)
    expect("uncoupled T1 vs Goland's 87 rad/s", om[1], 87.0, 2e-3)

    print("Aerodynamics")
    q0 = np.array(q_matrix(0.0))
    want = np.zeros((4, 4))
    for r, (_, f, _) in enumerate(MODES):
        if f == "torsion":
            want[r, r] = 4.0 * math.pi * (A + 0.5) * B * B * SEMISPAN / 2.0
    for r, (_, fr, i) in enumerate(MODES):
        for c, (_, fc, j) in enumerate(MODES):
            if fr == "bending" and fc == "torsion":  # -4 pi b int phi psi (lift of the twist)
                want[r, c] = -4.0 * math.pi * B * sum(w * phi(i, y) * psi(j, y) for y, w in fine)
    expect_le("Q(0) vs steady strip theory (max abs error / max)", float(np.max(abs(q0 - want))) / np.max(abs(want)), 1e-13)
    # the 24-station integration against a 64-station one at a high k
    qf = np.array(project(strip_q(3.0), fine))
    expect_le("Q(3): %d vs 64 Gauss stations (relative)" % N_GAUSS,
              float(np.max(abs(np.array(q_matrix(3.0)) - qf))) / np.max(abs(qf)), 1e-13)
    # torsional divergence: lowest positive real q with det(K - q Q(0)) = 0
    qd = 1.0 / max(np.linalg.eigvals(np.linalg.solve(np.array(kk), q0)).real)
    expect("torsional divergence speed (m/s) vs closed form", math.sqrt(2 * qd / RHO), divergence_speed(), 1e-10)

    print("Flutter determinant")
    pts = neutral_points(mm, kk, RHO, q_matrix)
    v, w, k, branch = pts[0]
    print("  analytic Q: V_F = %.4f m/s, omega_F = %.4f rad/s (%.3f Hz), k_F = %.6f, branch %s"
          % (v, w, w / (2 * math.pi), k, branch))
    for key, value in (("speed", v), ("omega", w), ("k", k)):
        expect("%s (constant in the generator)" % key, value, EXACT[key], 2e-6)
    expect("V_F within 1 %% of Goland's %g m/s" % PUBLISHED["speed"], v, PUBLISHED["speed"], 1e-2)
    expect("omega_F within 1.5 %% of Goland's %g rad/s" % PUBLISHED["omega"], w, PUBLISHED["omega"], 1.5e-2)
    for label, i_alt in (("I = 8.64 about the c.g.", I_EA + MASS * D_CG ** 2),
                         ("I = 8.64 about mid-chord", I_EA + MASS * (D_CG ** 2 - (0.07 * CHORD) ** 2))):
        m_alt, k_alt = structure(i_alt)
        va, wa, _, _ = neutral_points(m_alt, k_alt, RHO, q_matrix)[0]
        print("  (other reading, %s: V_F = %.2f m/s (%+.1f %%), omega_F = %.2f rad/s)"
              % (label, va, 100 * (va / PUBLISHED["speed"] - 1), wa))

    print("Generated files")
    with tempfile.TemporaryDirectory() as tmp:
        write_all(tmp)
        chk.files_match(outputs(), OUT)
        d = os.path.join(tmp, DIRNAME)
        man = ts.read_manifest(os.path.join(d, "manifest.toml"))
        st = ts.read_op4_ascii(os.path.join(d, "structure.op4"))
        ae = ts.read_op4_ascii(os.path.join(d, "aero.op4"))
        assert man["aero"]["k"] == K_TABLE and man["flight_condition"]["g"] == 0.0
        assert [m["name"] for m in man["modes"]] == [md[0] for md in MODES]
        expect_le("MHH, KHH read back (max abs error)",
                  max(float(np.max(abs(np.array(st["MHH"]) - np.array(mm)))),
                      float(np.max(abs(np.array(st["KHH"]) - np.array(kk))))), 0.0)
        qs = [ae[nm] for nm in man["aero"]["qhh_names"]]
        err = max(float(np.max(abs(np.array(qs[i]) - np.array(q_matrix(k))))) for i, k in enumerate(K_TABLE))
        expect_le("QHH read back (max abs error)", err, 0.0)
        vt, wt, kt, _ = neutral_points(st["MHH"], st["KHH"], man["flight_condition"]["rho"],
                                       ts.interp_table(K_TABLE, qs))[0]
        print("  table (linear in k): V_F = %.4f m/s, omega_F = %.4f rad/s, k_F = %.6f" % (vt, wt, kt))
        expect("table V_F vs analytic (interpolation error)", vt, EXACT["speed"], 2e-3)
        expect("table omega_F vs analytic (interpolation error)", wt, EXACT["omega"], 2e-3)
    return chk.verdict()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="self-test (needs numpy); writes nothing")
    args = ap.parse_args()
    if args.check:
        sys.exit(check())
    write_all(OUT)
    print("wrote", os.path.relpath(os.path.join(OUT, DIRNAME), ROOT))


if __name__ == "__main__":
    main()
