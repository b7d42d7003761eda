//! The run-time chosen mat-vec kernels of the plant step agree with the baseline kernel to the
//! rounding bound of `aeroplant::plant::kernels` (2 γ_m Σ|a_ij z_j| per row, γ_m = m u/(1 − m u)),
//! on random matrices of the plant's sizes and over 1000 steps of the bundled model; and
//! `AEROPLANT_KERNEL` names pick the kernel they say.

use aeroplant::config::{builtin_with, Overrides};
use aeroplant::plant::kernels::{agreement_bound, gamma, gemv_baseline, GemvKernel, KernelKind};
use aeroplant::plant::{DiscretePlant, StepOutcome};

/// xorshift64*: reproducible values in [−1, 1) without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (v >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn available() -> Vec<GemvKernel> {
    KernelKind::ALL.into_iter().filter_map(GemvKernel::new).collect()
}

#[test]
fn kernels_agree_with_baseline_within_the_rounding_bound_on_random_matrices() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    // (rows, columns): tails of every register width, the plant's sizes (n states × n + inputs,
    // dense output rows × n + inputs) up to n = 300, one block of more than 192 rows.
    let shapes = [
        (1, 1),
        (3, 5),
        (4, 4),
        (7, 9),
        (13, 16),
        (20, 23),
        (33, 36),
        (63, 66),
        (96, 143),
        (140, 143),
        (197, 200),
        (300, 303),
    ];
    for kern in available() {
        for &(nr, nc) in &shapes {
            // entries spread over six decades with both signs (cancellation exercises the bound)
            let a: Vec<f64> = (0..nr * nc).map(|_| rng.next() * 10f64.powf(3.0 * rng.next())).collect();
            let z: Vec<f64> = (0..nc).map(|_| rng.next() * 10f64.powf(3.0 * rng.next())).collect();
            let (mut yb, mut yk, mut bound) = (vec![0.0; nr], vec![f64::NAN; nr], vec![0.0; nr]);
            gemv_baseline(&mut yb, &a, &z);
            kern.gemv(&mut yk, &a, &z);
            agreement_bound(&mut bound, &a, &z);
            for i in 0..nr {
                let d = (yk[i] - yb[i]).abs();
                assert!(
                    d <= bound[i],
                    "{:?} {nr}x{nc} row {i}: |{} − {}| = {d:e} > bound {:e}",
                    kern.kind(),
                    yk[i],
                    yb[i],
                    bound[i]
                );
            }
            // and the bound is a rounding bound, not a loose one: below 1e-11 of Σ|a z| at m ≤ 303
            let sum_abs: f64 = (0..nc).map(|j| (a[j * nr] * z[j]).abs()).sum();
            assert!(bound[0] <= 1e-11 * sum_abs.max(f64::MIN_POSITIVE), "bound {:e}", bound[0]);
        }
    }
}

#[test]
fn kernel_names_of_the_environment_variable() {
    assert_eq!(GemvKernel::from_name(Some("baseline")).kind(), KernelKind::Baseline);
    assert_eq!(GemvKernel::from_name(None).kind(), KernelKind::best());
    assert_eq!(GemvKernel::from_name(Some("auto")).kind(), KernelKind::best());
    for k in KernelKind::ALL {
        let want = if k.available() { k } else { KernelKind::best() };
        assert_eq!(GemvKernel::from_name(Some(k.name())).kind(), want);
    }
}

fn bundled_plant() -> DiscretePlant {
    let (artifact, _) = aeroplant::daemon::bundled_model().unwrap();
    builtin_with(&Overrides::default()).unwrap().build_plant(&artifact.model).unwrap()
}

/// ‖·‖₂ of a slice.
fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The plant stepped with the baseline kernel and with the dispatched one, 1000 steps of the
/// bundled model under a small doublet and gust: the states differ by at most the propagated
/// rounding bound. With δ_k = x_d,k − x_b,k and e_k the two kernels' rounding on z_b,k,
/// δ_k+1 = Φ δ_k + r_k, |r_k| ≤ 2γ|G||z_b,k| + γ|G||δ_k| (rowwise, G = [Φ Γ]), so
/// ‖δ_k‖ ≤ β_k = Σ_j<k ‖Φ^(k−1−j)‖_F (‖2γ|G||z_b,j|‖ + γ‖G‖_F β_j). The outputs then differ by
/// at most ‖[C D]_i‖ β_k + the output product's own bound + the rounding of the trim/totals
/// additions (2u|y_i| each, two for α = α0 + w/V).
#[test]
fn dispatched_plant_tracks_the_baseline_plant_over_1000_steps_of_the_bundled_model() {
    let mut pb = bundled_plant();
    pb.set_kernel(KernelKind::Baseline).unwrap();
    let mut pd = pb.clone();
    pd.set_kernel(KernelKind::best()).unwrap();
    let (n, nc, ng, ny) = (pb.n_states(), pb.n_inputs(), pb.gusts().len(), pb.n_outputs());
    let nz = n + nc + ng;
    let g: Vec<f64> = pb.state_update_matrix().to_vec();
    let gamma_m = gamma(nz);
    let g_fro = norm(&g);
    let sys = pb.combined().clone();
    let phi = pb.phi().clone();
    let u = f64::EPSILON / 2.0;
    // ‖Φ^p‖_F, p = 0 .. 999
    let steps = 1000;
    let mut pow_norm = Vec::with_capacity(steps);
    let mut pw = nalgebra::DMatrix::<f64>::identity(n, n);
    for _ in 0..steps {
        pow_norm.push(pw.norm());
        pw = &phi * &pw;
    }
    // the output rows of [C D] and their 2-norms over the state columns
    let row_norm: Vec<f64> = (0..ny).map(|i| sys.c.row(i).norm()).collect();
    let (mut yb, mut yd) = (vec![0.0; ny], vec![0.0; ny]);
    let mut r0 = Vec::with_capacity(steps); // ‖2γ|G||z_b,j|‖ per step
    let mut beta = vec![0.0; steps + 1];
    let mut bound = vec![0.0; n];
    let mut zb = vec![0.0; nz];
    let (mut max_dx, mut max_ratio) = (0.0f64, 0.0f64);
    let trim = pb.trim_command().to_vec();
    let mut cmd = trim.clone();
    for k in 0..steps {
        // z_b,k = [x_b,k; u_k; ġ_k] as the step forms it
        zb[..n].copy_from_slice(pb.state());
        for c in 0..nc {
            cmd[c] = trim[c] + if c == 0 && (200..400).contains(&k) { 2e-3 } else { 0.0 };
            zb[n + c] = cmd[c] - trim[c];
        }
        let gust: Vec<f64> = (0..ng).map(|_| if (100..150).contains(&k) { 0.05 } else { 0.0 }).collect();
        zb[n + nc..].copy_from_slice(&gust);
        agreement_bound(&mut bound, &g, &zb);
        r0.push(norm(&bound));
        assert_eq!(pb.step_with_gust(&cmd, &gust, &mut yb), StepOutcome::Ok, "step {k}");
        assert_eq!(pd.step_with_gust(&cmd, &gust, &mut yd), StepOutcome::Ok, "step {k}");
        beta[k + 1] = (0..=k).map(|j| pow_norm[k - j] * (r0[j] + gamma_m * g_fro * beta[j])).sum();
        let b = beta[k + 1] * (1.0 + 1e-6); // the bound's own evaluation (relative ~k·n·u)
        let dx: Vec<f64> = pb.state().iter().zip(pd.state()).map(|(a, b)| a - b).collect();
        let ndx = norm(&dx);
        assert!(ndx <= b, "step {k}: ‖δx‖ = {ndx:e} > bound {b:e}");
        max_dx = max_dx.max(ndx);
        if b > 0.0 {
            max_ratio = max_ratio.max(ndx / b);
        }
        // outputs: every row the product computes (the totals after them add a trim)
        let mut zn = zb.clone();
        zn[..n].copy_from_slice(pb.state());
        let h: Vec<f64> = sys.c.iter().chain(sys.d.iter()).copied().collect();
        let mut hb = vec![0.0; ny];
        agreement_bound(&mut hb, &h, &zn);
        let rows = sys.total_rows.map_or(ny, |t| t.first_row);
        let yb_bound: Vec<f64> =
            (0..rows).map(|i| row_norm[i] * b + hb[i] + 2.0 * u * (yb[i].abs() + yd[i].abs())).collect();
        for i in 0..rows {
            assert!((yb[i] - yd[i]).abs() <= yb_bound[i], "step {k} output {i}: {} vs {}", yb[i], yd[i]);
        }
        if let Some(t) = sys.total_rows {
            let [iu, iw, it] = t.sources;
            let v = t.trim[0];
            let src = [yb_bound[iu], yb_bound[iw] / v, yb_bound[it]];
            for (q, s) in src.iter().enumerate() {
                let i = t.first_row + q;
                let tol = s + 4.0 * u * (yb[i].abs() + yd[i].abs());
                assert!((yb[i] - yd[i]).abs() <= tol, "step {k} total {i}: {} vs {}", yb[i], yd[i]);
            }
        }
    }
    eprintln!(
        "kernel {:?}: n = {n}, max ‖δx‖ over 1000 steps {max_dx:e}, max ‖δx‖/bound {max_ratio:.2e}, final bound {:e}",
        pd.kernel(),
        beta[steps]
    );
    // the run moved the plant (the comparison is not of zeros)
    assert!(norm(pb.state()) > 1e-6, "‖x‖ = {}", norm(pb.state()));
}

#[test]
fn batched_product_is_each_kernels_own_matvec_bit_for_bit_on_every_edge_shape() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    // rows: below, at and across the panel heights (6 for AVX-512, 4 for AVX2), the plant's
    // n = 140 and its dense output rows; columns: none, below the baseline's four, odd, 143.
    let shapes = [(1, 1), (2, 0), (3, 5), (5, 3), (6, 7), (7, 4), (11, 9), (13, 16), (25, 31), (140, 143), (23, 143)];
    // runs: one, partial vectors and tiles of every kernel, exact tiles, a tile and one more.
    let runs = [1, 2, 3, 4, 5, 7, 8, 9, 12, 13, 16, 31, 32, 33, 40, 65];
    for kern in available() {
        for &(nr, nz) in &shapes {
            let a: Vec<f64> = (0..nr * nz).map(|_| rng.next()).collect();
            let packed = kern.pack(&a, nr, nz);
            for &k in &runs {
                // runs inner: entry j of run c at j·k + c
                let z: Vec<f64> = (0..nz * k).map(|_| rng.next()).collect();
                let mut out = vec![f64::NAN; nr * k];
                kern.gemm(&mut out, &packed, &z, k);
                let mut col = vec![0.0; nz];
                let mut want = vec![0.0; nr];
                for c in 0..k {
                    for (j, v) in col.iter_mut().enumerate() {
                        *v = z[j * k + c];
                    }
                    kern.gemv(&mut want, &a, &col);
                    for i in 0..nr {
                        assert_eq!(
                            out[i * k + c].to_bits(),
                            want[i].to_bits(),
                            "{:?}: {nr} x {nz}, K = {k}: row {i} of run {c}",
                            kern.kind()
                        );
                    }
                }
                // a prefix of the runs leaves the others alone
                if k > 1 {
                    let used = k / 2 + 1;
                    let mut part = vec![7.0; nr * k];
                    kern.gemm_prefix(&mut part, &packed, &z, k, used);
                    for i in 0..nr {
                        for c in 0..k {
                            let v = part[i * k + c];
                            if c < used {
                                assert_eq!(v.to_bits(), out[i * k + c].to_bits(), "{:?} prefix", kern.kind());
                            } else {
                                assert_eq!(v, 7.0, "{:?} prefix wrote run {c}", kern.kind());
                            }
                        }
                    }
                }
            }
        }
    }
}
