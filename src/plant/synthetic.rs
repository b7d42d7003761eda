//! Deterministic synthetic [`ContinuousModel`]s with the real output layout, for tests and the
//! bench (no dependency on an assembled case).
//!
//! [`synthetic_aircraft`] builds states u, w, q, θ, β, p, r, φ, then (ξ, ξ̇) per elastic mode,
//! then lag states. A is **block lower triangular** (2×2 mode blocks, real lag poles, coupling
//! only from earlier to later blocks), so its eigenvalues are exactly those of the diagonal
//! blocks and are returned alongside — stability is by construction. Outputs select states:
//! `u w q theta beta p r phi`, `eta_<i>`, `eta_dot_<i>` (labelled with the mode name). Inputs are
//! [δ, δ̇, δ̈] per surface.

use nalgebra::{Complex, DMatrix};

use crate::statespace::{ContinuousModel, Signal, Trim};

/// Small deterministic generator (SplitMix64), uniform in [-1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A synthetic model and the exact eigenvalues of its A.
#[derive(Debug, Clone)]
pub struct SyntheticModel {
    pub model: ContinuousModel,
    pub eigenvalues: Vec<Complex<f64>>,
}

/// `n_modes` elastic modes (E01, E02, …; ω from 12 rad/s up, ζ = 2 %), `n_lags` lag states
/// (poles −30 … −150 s⁻¹), one set of [δ, δ̇, δ̈] columns per surface. States:
/// 8 + 2·n_modes + n_lags.
pub fn synthetic_aircraft(n_modes: usize, n_lags: usize, surfaces: &[&str], seed: u64) -> SyntheticModel {
    let mut rng = Rng(seed ^ 0xA5A5_5A5A_DEAD_BEEF);
    let nr = 8;
    let n = nr + 2 * n_modes + n_lags;
    let nc = surfaces.len();
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut eig = Vec::with_capacity(n);
    // 2×2 blocks [[0, 1], [−ω², −2ζω]] on (pos, rate) index pairs; eigenvalues −ζω ± iω√(1−ζ²).
    let mut block = |a: &mut DMatrix<f64>, i: usize, j: usize, w: f64, z: f64| {
        a[(i, j)] = 1.0;
        a[(j, i)] = -w * w;
        a[(j, j)] = -2.0 * z * w;
        let wd = w * (1.0 - z * z).sqrt();
        eig.push(Complex::new(-z * w, wd));
        eig.push(Complex::new(-z * w, -wd));
    };
    // Rigid body: (u, θ) phugoid, (w, q) short period, (β, r) Dutch roll, (p, φ) roll pair.
    let rigid = ["u", "w", "q", "theta", "beta", "p", "r", "phi"];
    block(&mut a, 0, 3, 0.12, 0.08);
    block(&mut a, 1, 2, 3.2, 0.55);
    block(&mut a, 4, 6, 2.1, 0.18);
    block(&mut a, 7, 5, 1.1, 0.9);
    let mode_names: Vec<String> = (1..=n_modes).map(|k| format!("E{k:02}")).collect();
    for k in 0..n_modes {
        let w = 12.0 * (1.0 + 0.6 * k as f64);
        block(&mut a, nr + 2 * k, nr + 2 * k + 1, w, 0.02);
    }
    for l in 0..n_lags {
        let i = nr + 2 * n_modes + l;
        let p = -(30.0 + 120.0 * l as f64 / n_lags.max(1) as f64);
        a[(i, i)] = p;
        eig.push(Complex::new(p, 0.0));
    }
    // Block-lower-triangular coupling: block b (from index start_b) only sees earlier blocks.
    let block_start = |i: usize| -> usize {
        if i < nr {
            0
        } else if i < nr + 2 * n_modes {
            nr + 2 * ((i - nr) / 2)
        } else {
            i
        }
    };
    for i in nr..n {
        let lo = block_start(i);
        for j in 0..lo {
            if rng.next() > 0.3 {
                a[(i, j)] = 0.05 * rng.next() * a[(i, i)].abs().max(1.0);
            }
        }
    }
    let mut b = DMatrix::<f64>::zeros(n, 3 * nc);
    for i in 0..n {
        let scale = a[(i, i)].abs().max(1.0);
        for s in 0..nc {
            b[(i, s)] = 0.5 * rng.next() * scale;
            b[(i, nc + s)] = 0.02 * rng.next() * scale;
            b[(i, 2 * nc + s)] = 0.001 * rng.next() * scale;
        }
    }
    let units_rigid = ["m/s", "m/s", "rad/s", "rad", "rad", "rad/s", "rad/s", "rad"];
    let mut states: Vec<Signal> = rigid.iter().zip(units_rigid).map(|(s, u)| Signal::new(*s, u)).collect();
    for m in &mode_names {
        states.push(Signal::new(format!("xi:{m}"), "1"));
        states.push(Signal::new(format!("xidot:{m}"), "1/s"));
    }
    for l in 0..n_lags {
        states.push(Signal::new(format!("lag:{l}"), "1"));
    }
    // Outputs: rigid, then all ξ, then all ξ̇ (selection rows).
    let mut out_idx: Vec<usize> = (0..nr).collect();
    out_idx.extend((0..n_modes).map(|k| nr + 2 * k));
    out_idx.extend((0..n_modes).map(|k| nr + 2 * k + 1));
    let ny = out_idx.len();
    let mut c = DMatrix::<f64>::zeros(ny, n);
    let mut outputs = Vec::with_capacity(ny);
    for (r, &i) in out_idx.iter().enumerate() {
        c[(r, i)] = 1.0;
        let s = &states[i];
        // Modal outputs under the protocol's names, as assembly names them.
        let out = if let Some(m) = s.name.strip_prefix("xi:") {
            Signal::labelled(aeroplant_proto::outputs::modal_coordinate(r + 1 - nr), &s.unit, m)
        } else if let Some(m) = s.name.strip_prefix("xidot:") {
            Signal::labelled(aeroplant_proto::outputs::modal_rate(r + 1 - nr - n_modes), &s.unit, m)
        } else {
            s.clone()
        };
        outputs.push(out);
    }
    let d = DMatrix::<f64>::zeros(ny, 3 * nc);
    let mut inputs = Vec::new();
    for (kind, unit) in [("delta", "rad"), ("deltadot", "rad/s"), ("deltaddot", "rad/s^2")] {
        for s in surfaces {
            inputs.push(Signal::new(format!("{kind}:{s}"), unit));
        }
    }
    SyntheticModel {
        model: ContinuousModel {
            a,
            b,
            c,
            d,
            states,
            inputs,
            outputs,
            surfaces: surfaces.iter().map(|s| s.to_string()).collect(),
            gusts: Vec::new(),
            n_sensor_outputs: 0,
            scenario: "aeroelastic".into(),
            trim: Trim {
                v_m_s: 200.0,
                rho_kg_m3: 0.7,
                q_pa: 14_000.0,
                mach: 0.6,
                alpha0_rad: 0.05,
                theta0_rad: 0.05,
                g_m_s2: 9.80665,
            },
            thrust: None,
        },
        eigenvalues: eig,
    }
}

/// A bare model from matrices (names `x0…`, outputs `y0…`, surfaces `s0…`), for small tests.
pub fn model_from_matrices(a: DMatrix<f64>, b: DMatrix<f64>, c: DMatrix<f64>, d: DMatrix<f64>) -> ContinuousModel {
    let (n, ny) = (a.nrows(), c.nrows());
    let nc = b.ncols() / 3;
    ContinuousModel {
        states: (0..n).map(|i| Signal::new(format!("x{i}"), "1")).collect(),
        inputs: (0..3 * nc).map(|i| Signal::new(format!("u{i}"), "1")).collect(),
        outputs: (0..ny).map(|i| Signal::new(format!("y{i}"), "1")).collect(),
        surfaces: (0..nc).map(|i| format!("s{i}")).collect(),
        gusts: Vec::new(),
        n_sensor_outputs: 0,
        a,
        b,
        c,
        d,
        scenario: "test".into(),
        trim: Trim {
            v_m_s: 1.0,
            rho_kg_m3: 1.0,
            q_pa: 1.0,
            mach: 0.0,
            alpha0_rad: 0.0,
            theta0_rad: 0.0,
            g_m_s2: 9.80665,
        },
        thrust: None,
    }
}
