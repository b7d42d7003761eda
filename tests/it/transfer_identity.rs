//! Transfer-function identity: for complex s, the state space's
//! C (sI − A)⁻¹ (B_v + s B_v̇ + s² B_v̈) on the ξ rows equals the solution of
//! [M s² + C s + K − q Q_s(sb/V)] ξ = [q Q_v(sb/V) − M_v s²] v with the same (fitted,
//! derivative-substituted) Q, over every input channel v: the control surfaces and the gust
//! columns (M_v = 0 there). Every scenario of Table 1, both fits, on male-uav and bah_plane.
//!
//! Tolerance: both sides are one complex LU solve of an O(100) system; the state-space side has
//! condition ≈ ‖sI − A‖‖(sI − A)⁻¹‖ ≲ 1e6 here (lag poles to 1e3 rad/s against rigid modes at
//! 1e-2), so 1e-8 relative (Frobenius) leaves a margin over eps·cond ≈ 1e-10.

use std::path::Path;

use aeroplant::cli::model_args::{self, ModelArgs};
use aeroplant::unified::aeroelastic::{direct_transfer, state_space_transfer, ElasticSelection};
use aeroplant::unified::Scenario;
use clap::Parser;
use nalgebra::Complex;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng as SmallRng;

#[derive(Parser)]
struct Wrap {
    #[command(flatten)]
    m: ModelArgs,
}

fn args(fit: &str) -> ModelArgs {
    Wrap::parse_from(["x", "--fit", fit]).m
}

fn check_case(dir: &str, elastic: ElasticSelection, label: &str) -> f64 {
    let l = model_args::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(dir)).unwrap();
    let mut worst = 0.0f64;
    for fit in ["roger", "minimum-state"] {
        let a = args(fit);
        for sc in Scenario::ALL {
            let res = model_args::assemble_with(&l, &a, sc, elastic.clone()).unwrap().result;
            let m = &res.assembled.model;
            let n = res.mode_idx.len();
            // Input channels: the surfaces, then the gust axes (the identity covers both).
            let nc = m.n_channels();
            if label.starts_with("male-uav") {
                assert_eq!(m.gusts, ["w_gust", "v_gust"], "{label}: the bundled case has gust columns");
            }
            let fc = &l.case.flight;
            let mut rng = SmallRng::seed_from_u64(42);
            for _ in 0..8 {
                let s = Complex::new(rng.gen_range(-20.0..5.0), rng.gen_range(-80.0..80.0));
                assert!(nc > 0, "{label}: the transfer identity needs control surfaces");
                let ss = state_space_transfer(&m.a, &m.b, n, nc, s).unwrap();
                let fd =
                    direct_transfer(&res.structure, &res.aero, fc.q(), fc.v, l.case.reference.b_semichord, s).unwrap();
                let rel = (&ss - &fd).norm() / fd.norm();
                assert!(rel < 1e-8, "{label} {fit} {}: s = {s}: relative difference {rel:e}", sc.name());
                worst = worst.max(rel);
            }
        }
    }
    eprintln!("{label}: worst transfer-function identity residual {worst:.3e}");
    worst
}

#[test]
fn male_uav_transfer_identity_all_scenarios_both_fits() {
    check_case("config/cases/male-uav", ElasticSelection::FirstN(6), "male-uav (6 elastic)");
    check_case("config/cases/male-uav", ElasticSelection::All, "male-uav (13 elastic)");
}

/// bah_plane has no controls: check the homogeneous identity instead — every eigenvalue λ of A
/// makes the modal impedance M λ² + C λ + K − q Q(λ b/V) singular (smallest singular value
/// relative to the largest).
#[test]
fn bah_plane_eigenvalues_are_roots_of_the_modal_impedance() {
    let l = model_args::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/bah_plane")).unwrap();
    let mut worst = 0.0f64;
    for fit in ["roger", "minimum-state"] {
        let res =
            model_args::assemble_with(&l, &args(fit), Scenario::Aeroelastic, ElasticSelection::All).unwrap().result;
        let fc = &l.case.flight;
        let b = l.case.reference.b_semichord;
        let pairs = aeroplant::analysis::eig(&res.assembled.model.a, "A").unwrap();
        let (st, ae) = (&res.structure, &res.aero);
        let n = st.m.nrows();
        for pr in pairs.iter().filter(|p| p.value.im > 1.0) {
            let s = pr.value;
            let p = s * (b / fc.v);
            let c = |m: &nalgebra::DMatrix<f64>| m.map(|x| Complex::new(x, 0.0));
            let mut q = c(&ae.a0) + c(&ae.a1) * p + c(&ae.a2) * (p * p);
            for a in 0..ae.n_lag() {
                let f = p / (p - Complex::new(ae.r[a], 0.0));
                for i in 0..n {
                    for j in 0..n {
                        q[(i, j)] += f * ae.d[(i, a)] * ae.e_s[(a, j)];
                    }
                }
            }
            let z = c(&st.m) * (s * s) + c(&st.c) * s + c(&st.k) - q * Complex::new(fc.q(), 0.0);
            let sv = z.singular_values();
            let rel = sv.min() / sv.max();
            worst = worst.max(rel);
            assert!(rel < 1e-9, "{fit}: λ = {s}: σ_min/σ_max = {rel:e}");
        }
    }
    eprintln!("bah_plane: worst σ_min/σ_max of the modal impedance at the eigenvalues {worst:.3e}");
}
