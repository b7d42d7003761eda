//! Analytic limits of the DLM (each an acceptance item; tolerances stated and justified at each
//! test, the measured numbers are in docs/dlm.md):
//!
//! (a) steady lift slope of high-aspect-ratio rectangular wings against Prandtl's lifting-line
//!     theory (Glauert's series solution);
//! (b) low-aspect-ratio wings against Helmbold's formula and the slender-wing limit π AR/2;
//! (c) the 2-D limit: the mid-span strip of a very long oscillating wing against Theodorsen's
//!     lift and moment in pitch and plunge at several k;
//! (d) the Prandtl–Glauert Mach dependence of the steady lift slope (M = 0, 0.5, 0.8), against
//!     Helmbold's compressible formula and exactly against the Göthert-stretched wing;
//! (e) M >= 1, negative or NaN k, and bad panels are errors naming the value or the panel.

use aeroplant_dlm::{Aic, AicOptions, Complex, DlmError, Panel, PanelSet, WingSpec, C64};
use nalgebra::DMatrix;

const PI: f64 = std::f64::consts::PI;

/// Steady lift slope per radian of a panel set (uniform angle of attack).
fn lift_slope(set: &PanelSet, mach: f64) -> f64 {
    let aic = Aic::new(set, mach, 0.5, AicOptions::default()).unwrap();
    let w = DMatrix::from_element(set.len(), 1, Complex::new(1.0, 0.0));
    let dcp = aic.qjj_times(0.0, &w).unwrap();
    let lift: f64 = (0..set.len()).map(|j| dcp[(j, 0)].re * set.geom[j].area * set.geom[j].normal[2]).sum();
    lift / set.area()
}

/// Glauert's solution of Prandtl's lifting-line equation for a rectangular wing of aspect ratio
/// `ar` with section slope 2π: CL_α = π AR A1 (`m` odd Fourier terms, collocation over the half
/// span).
fn lifting_line_rect(ar: f64, m: usize) -> f64 {
    // sum_n A_n sin(nθ) (4 b/(a0 c) + n/sin θ) = α, with b/c = AR, a0 = 2π; n = 1, 3, 5, ...
    let mu = 4.0 * ar / (2.0 * PI);
    let mut a = DMatrix::<f64>::zeros(m, m);
    let rhs = nalgebra::DVector::<f64>::from_element(m, 1.0);
    for i in 0..m {
        let th = (i as f64 + 1.0) * PI / (2.0 * m as f64);
        for j in 0..m {
            let n = (2 * j + 1) as f64;
            a[(i, j)] = (n * th).sin() * (mu + n / th.sin());
        }
    }
    let x = a.lu().solve(&rhs).unwrap();
    PI * ar * x[0]
}

fn helmbold(ar: f64, beta: f64) -> f64 {
    2.0 * PI * ar / (2.0 + (ar * ar * beta * beta + 4.0).sqrt())
}

/// (a) AR 8 and 20. Lifting-line theory is the large-AR asymptote of lifting-surface theory:
/// it neglects the chordwise (lifting-surface) effects, of relative order c/b, and so
/// over-predicts the slope of a rectangular wing by a few percent at AR 8 and about half that at
/// AR 20. The VLM (converged to 0.3 % at this lattice: 4.615 at 6 x 96, 4.601 at 12 x 192) must
/// come out below it, by less than 6 % at AR 8 and 3 % at AR 20, and closer at AR 20 (the
/// difference shrinks like 1/AR); measured -4.60 % and -1.45 %.
#[test]
fn a_high_aspect_ratio_lift_slope_vs_lifting_line() {
    let mut errs = Vec::new();
    for (ar, tol) in [(8.0, 0.06), (20.0, 0.03)] {
        let set = WingSpec::rectangular(ar, 1.0, 6, 48).panel_set().unwrap();
        let vlm = lift_slope(&set, 0.0);
        let ll = lifting_line_rect(ar, 40);
        let err = vlm / ll - 1.0;
        eprintln!("(a) AR {ar}: VLM CL_alpha {vlm:.4}, lifting line {ll:.4}, {:+.2} %", 100.0 * err);
        assert!(err < 0.0 && -err < tol, "AR {ar}: {vlm} vs {ll} ({err:+.4})");
        errs.push(-err);
    }
    assert!(errs[1] < 0.6 * errs[0], "the lifting-line difference must shrink with AR: {errs:?}");
}

/// (b) AR 1 against Helmbold (which fits lifting-surface results of low-AR rectangular wings to
/// a few percent: tolerance 4 %; measured +2.2 %), and AR 0.1 against the slender-wing limit
/// π AR/2, approached from above as O(AR): tolerance 3 %; measured +1.6 % (the lattice needs
/// narrow strips here: 60 strips over the span).
#[test]
fn b_low_aspect_ratio_vs_helmbold_and_slender_wing() {
    let set = WingSpec::rectangular(1.0, 1.0, 16, 12).panel_set().unwrap();
    let vlm = lift_slope(&set, 0.0);
    let h = helmbold(1.0, 1.0);
    eprintln!("(b) AR 1: VLM {vlm:.4}, Helmbold {h:.4}, {:+.2} %", 100.0 * (vlm / h - 1.0));
    assert!((vlm / h - 1.0).abs() < 0.04, "AR 1: {vlm} vs Helmbold {h}");
    let set = WingSpec::rectangular(0.1, 1.0, 20, 30).panel_set().unwrap();
    let vlm = lift_slope(&set, 0.0);
    let sw = PI * 0.1 / 2.0;
    eprintln!(
        "(b) AR 0.1: VLM {vlm:.5}, slender wing {sw:.5} ({:+.2} %), Helmbold {:.5}",
        100.0 * (vlm / sw - 1.0),
        helmbold(0.1, 1.0)
    );
    assert!(vlm > sw && vlm / sw - 1.0 < 0.03, "AR 0.1: {vlm} vs pi AR/2 {sw}");
}

/// Bessel functions J0, J1, Y0, Y1 by their power series (x <= 4 here).
fn bessel(x: f64) -> (f64, f64, f64, f64) {
    let euler = 0.577_215_664_901_532_9;
    let q = x * x / 4.0;
    let (mut j0, mut j1, mut s0, mut s1) = (0.0, 0.0, 0.0, 0.0);
    let mut t0 = 1.0; // (−q)^m/(m!)²
    let mut t1 = x / 2.0; // (−1)^m (x/2)^{2m+1}/(m!(m+1)!)
    let mut h = 0.0; // harmonic number H_m
    for m in 0..60 {
        if m > 0 {
            t0 *= -q / (m as f64 * m as f64);
            t1 *= -q / (m as f64 * (m as f64 + 1.0));
            h += 1.0 / m as f64;
        }
        j0 += t0;
        j1 += t1;
        s0 -= t0 * h; // Y0 series: −Σ (−q)^m H_m/(m!)²
        let h1 = h + 1.0 / (m as f64 + 1.0);
        s1 += t1 * (h + h1); // ψ(m+1) + ψ(m+2) = H_m + H_{m+1} − 2γ
    }
    let y0 = (2.0 / PI) * ((x / 2.0).ln() + euler) * j0 + (2.0 / PI) * s0;
    let y1 = -2.0 / (PI * x) + (2.0 / PI) * ((x / 2.0).ln() + euler) * j1 - (1.0 / PI) * s1;
    (j0, j1, y0, y1)
}

/// Theodorsen's function C(k) = H1⁽²⁾(k) / (H1⁽²⁾(k) + i H0⁽²⁾(k)).
fn theodorsen(k: f64) -> C64 {
    let (j0, j1, y0, y1) = bessel(k);
    let h0 = Complex::new(j0, -y0);
    let h1 = Complex::new(j1, -y1);
    h1 / (h1 + Complex::new(0.0, 1.0) * h0)
}

/// A straight unswept wing of chord 1 (LE at x = 0) with given strip edges in y and nx
/// chordwise panels per strip.
fn strip_wing(edges: &[f64], nx: usize) -> Vec<Panel> {
    let mut out = Vec::new();
    for w in edges.windows(2) {
        for i in 0..nx {
            let (x0, x1) = (i as f64 / nx as f64, (i + 1) as f64 / nx as f64);
            out.push(Panel { corners: [[x0, w[0], 0.0], [x1, w[0], 0.0], [x1, w[1], 0.0], [x0, w[1], 0.0]] });
        }
    }
    out
}

/// (c) A wing of span 400 chords (0.25-chord strips over the middle 8 chords, growing by 1.3 to
/// the tips), 20 chordwise panels; the mid-span strip's c_l and c_m (about the 1/4 chord) in
/// pitch about the 1/4 chord and in plunge against Theodorsen at k = 0.1, 0.3, 0.5, 1.0, as
/// errors relative to |c_l| (|c_l|/4 for c_m). Tolerance: 1.5 % on c_l, 3 % on c_m. The residual
/// 3-D effect at AR 400 is ~0.5 %; the constant-pressure boxes converge to the square-root
/// leading-edge singularity as 1/nx, which the moment feels most (quartic c_m pitch at k = 1: 4.7 %
/// with 10 boxes, 2.4 % with 20). Measured: quartic at most 0.8 % (c_l) and 2.4 % (c_m); the
/// default parabolic fit 1.14 % (c_l), 2.6 % (c_m, k ≤ 0.5) and 4.5 % (c_m at k = 1).
#[test]
fn c_two_dimensional_limit_vs_theodorsen() {
    use aeroplant_dlm::{IntegralApprox, SpanwiseFit};
    // The default (parabolic, Laschka) and the quartic with Desmarais. The moment at k = 1 is
    // where the methods differ: 4.4 % (parabolic) against 2.4 % (quartic) with 20 boxes, the same
    // with strips capped at 2 chords (4760 panels), so it is the parabolic fit's error at high k
    // over the receiving strip itself (what the quartic refinement of 1998 was made for), not the
    // wide outer strips: 5 % for the parabolic fit at k = 1, 3 % otherwise.
    for (options, cm_tol_k1) in [
        (AicOptions::default(), 0.05),
        (AicOptions { spanwise: SpanwiseFit::Quartic, approx: IntegralApprox::Desmarais, threads: 0 }, 0.03),
    ] {
        theodorsen_limit(options, cm_tol_k1);
    }
}

fn theodorsen_limit(options: AicOptions, cm_tol_k1: f64) {
    let mut half = vec![0.0];
    let mut y: f64 = 0.0;
    while y < 4.0 - 1e-9 {
        y += 0.25;
        half.push(y);
    }
    let mut w: f64 = 0.25;
    while y < 200.0 {
        w *= 1.3;
        y = (y + w).min(200.0);
        half.push(y);
    }
    let mut edges: Vec<f64> = half.iter().rev().map(|v| -v).collect();
    edges.extend_from_slice(&half[1..]);
    let nx = 20;
    let set = PanelSet::new(strip_wing(&edges, nx), vec![]).unwrap();
    let strip = edges.iter().position(|&e| e == 0.0).unwrap(); // strip just right of y = 0
    eprintln!("(c) {options:?}: {} panels", set.len());
    let b = 0.5;
    let aic = Aic::new(&set, 0.0, b, options).unwrap();
    let a = -0.5; // axis at the 1/4 chord
    let xa = 0.25;
    for k in [0.1, 0.3, 0.5, 1.0] {
        let kp = k / b;
        let wv = DMatrix::from_fn(set.len(), 2, |j, c| {
            let x = set.geom[j].control[0];
            if c == 0 {
                Complex::new(1.0, kp * (x - xa)) // pitch nose-up, unit α
            } else {
                Complex::new(0.0, k) // plunge down, unit h/b
            }
        });
        let dcp = aic.qjj_times(k, &wv).unwrap();
        let (mut cl, mut cm) = ([Complex::new(0.0, 0.0); 2], [Complex::new(0.0, 0.0); 2]);
        for i in 0..nx {
            let j = strip * nx + i;
            let g = &set.geom[j];
            for c in 0..2 {
                cl[c] += dcp[(j, c)] * g.chord;
                cm[c] += dcp[(j, c)] * g.chord * (xa - g.load[0]);
            }
        }
        let cc = theodorsen(k);
        let i = Complex::new(0.0, 1.0);
        let cl_pitch = (i * k + a * k * k + cc * 2.0 * (Complex::new(1.0, 0.0) + i * k * (0.5 - a))) * PI;
        let cm_pitch = (-(i * k) * (0.5 - a)
            + (0.125 + a * a) * k * k
            + cc * 2.0 * (a + 0.5) * (Complex::new(1.0, 0.0) + i * k * (0.5 - a)))
            * (PI / 2.0);
        let cl_plunge = (Complex::new(-k * k, 0.0) + i * k * cc * 2.0) * PI;
        let cm_plunge = (Complex::new(-a * k * k, 0.0) + i * k * cc * 2.0 * (a + 0.5)) * (PI / 2.0);
        for (name, got, want, scale) in [
            ("c_l pitch", cl[0], cl_pitch, cl_pitch.norm()),
            ("c_m pitch", cm[0], cm_pitch, cl_pitch.norm() / 4.0),
            ("c_l plunge", cl[1], cl_plunge, cl_plunge.norm()),
            ("c_m plunge", cm[1], cm_plunge, cl_plunge.norm() / 4.0),
        ] {
            let e = (got - want).norm() / scale;
            eprintln!("(c) k {k}: {name}: DLM {got:.4}, Theodorsen {want:.4}, error {:.2} %", 100.0 * e);
            let tol = match (name.starts_with("c_l"), k >= 1.0) {
                (true, _) => 0.015,
                (false, true) => cm_tol_k1,
                (false, false) => 0.03,
            };
            assert!(e < tol, "k {k} {name}: {got} vs {want} ({e:.4})");
        }
    }
}

/// (d) The PG Mach dependence of the steady lift slope of a rectangular AR 6 wing: the ratio
/// CL_α(M)/CL_α(0) against Helmbold's compressible formula (an approximation of lifting-surface
/// theory good to ~1-2 % on this ratio: tolerance 2 %), and exactly (1e-9) against the
/// incompressible wing stretched by 1/β in x (Göthert's rule, CL_α(M) = CL_α,inc(stretched)/β).
#[test]
fn d_prandtl_glauert_mach_dependence() {
    let ar = 6.0;
    let s0 = lift_slope(&WingSpec::rectangular(ar, 1.0, 8, 24).panel_set().unwrap(), 0.0);
    for m in [0.5, 0.8] {
        let beta = (1.0f64 - m * m).sqrt();
        let sm = lift_slope(&WingSpec::rectangular(ar, 1.0, 8, 24).panel_set().unwrap(), m);
        let ratio = sm / s0;
        let want = helmbold(ar, beta) / helmbold(ar, 1.0);
        eprintln!(
            "(d) M {m}: CL_alpha {sm:.4} / {s0:.4} = {ratio:.4}, Helmbold-PG {want:.4}, 1/beta {:.4}, {:+.2} %",
            1.0 / beta,
            100.0 * (ratio / want - 1.0)
        );
        assert!((ratio / want - 1.0).abs() < 0.02, "M {m}: ratio {ratio} vs {want}");
        let stretched = WingSpec::rectangular(ar, 1.0 / beta, 8, 24).panel_set().unwrap();
        let exact = lift_slope(&stretched, 0.0) / beta;
        assert!((sm / exact - 1.0).abs() < 1e-9, "M {m}: {sm} vs Göthert {exact}");
    }
}

/// The oscillatory AIC is continuous at k -> 0 (the increment vanishes with k).
#[test]
fn increment_vanishes_at_small_k() {
    let set = WingSpec { dihedral_deg: 10.0, sweep_le_deg: 20.0, ..WingSpec::rectangular(6.0, 1.0, 4, 8) }
        .panel_set()
        .unwrap();
    let aic = Aic::new(&set, 0.5, 0.5, AicOptions::default()).unwrap();
    let q0 = aic.qjj(0.0).unwrap();
    let q1 = aic.qjj(1e-7).unwrap();
    let e = (&q1 - &q0).iter().map(|z| z.norm()).fold(0.0, f64::max) / q0.iter().map(|z| z.norm()).fold(0.0, f64::max);
    assert!(e < 1e-5, "{e}");
}

/// (e) Errors name the value or the panel.
#[test]
fn e_errors() {
    let set = WingSpec::rectangular(4.0, 1.0, 2, 2).panel_set().unwrap();
    for m in [1.0, 1.5] {
        let e = Aic::new(&set, m, 0.5, AicOptions::default()).unwrap_err();
        assert!(matches!(e, DlmError::Mach { .. }), "{e}");
        assert!(e.to_string().starts_with(&format!("Mach {m}: must be < 1")), "{e}");
    }
    let e = Aic::new(&set, -0.2, 0.5, AicOptions::default()).unwrap_err().to_string();
    assert_eq!(e, "Mach -0.2: must be >= 0");
    let e = Aic::new(&set, f64::NAN, 0.5, AicOptions::default()).unwrap_err().to_string();
    assert_eq!(e, "Mach NaN: not a number");
    let aic = Aic::new(&set, 0.3, 0.5, AicOptions::default()).unwrap();
    assert_eq!(aic.qjj(-0.1).unwrap_err().to_string(), "k[0] = -0.1: reduced frequencies must be finite and >= 0");
    assert!(aic.qjj(f64::NAN).unwrap_err().to_string().starts_with("k[0] = NaN"));
    assert!(aeroplant_dlm::check_k(&[0.0, 0.1, f64::INFINITY]).unwrap_err().to_string().starts_with("k[2] = inf"));
    // a zero-span panel among good ones
    let mut panels = WingSpec::rectangular(4.0, 1.0, 2, 2).panels();
    let p = panels[5].corners;
    panels[5].corners = [p[0], p[1], [p[1][0], p[1][1], p[1][2]], [p[0][0], p[0][1], p[0][2]]];
    let e = PanelSet::new(panels, vec![]).unwrap_err().to_string();
    assert!(e.starts_with("panel 5: degenerate: zero span"), "{e}");
}
