//! [`BatchPlant`]: K independent runs of one discrete model stepped together, for campaigns of
//! many runs of the same plant.
//!
//! Owns the batched step and nothing else: the matrices, clamps, trim, divergence bound and the
//! mat-vec kernel are the [`DiscretePlant`]'s it is built from. The states are an (n + m) × K
//! block [X; U] (column k = run k), one matrix–matrix product [Φ Γ]·[X; U] per step, the same
//! actuator clamps and divergence guard per column, then one product of the dense rows of
//! [C D] with [X⁺; U] and the per-column output map.
//!
//! # Results
//!
//! The product is [`GemvKernel::gemm`](super::kernels::GemvKernel::gemm), whose column k is bit
//! for bit the plant's own mat-vec of column k (same fused chain per row, same order), so every
//! column equals the single [`DiscretePlant`] stepped with the same inputs, exactly; against a
//! plant with another kernel (e.g. `AEROPLANT_KERNEL=baseline`) the bound of
//! [`super::kernels`] holds. nalgebra's `gemm` is not used: it goes to `matrixmultiply`, which
//! allocates its packing buffers on every call and sums in its own order.
//!
//! The step allocates nothing, reads no clock and does no I/O.

use super::actuator::ActuatorClamp;
use super::discrete::{state_diverged, DiscretePlant, OutputMap, StepOutcome};
use super::kernels::{GemvKernel, KernelKind};

/// K runs of one discrete plant, stepped together (see the module doc).
#[derive(Debug, Clone)]
pub struct BatchPlant {
    kernel: GemvKernel,
    n: usize,
    nc: usize,
    ng: usize,
    ny: usize,
    k: usize,
    /// [Φ | Γ], column-major, n × nz.
    g: Vec<f64>,
    out_map: OutputMap,
    clamps: Vec<ActuatorClamp>,
    trim: Vec<f64>,
    max_norm_sq: f64,
    /// [X; U], nz × K (column = run).
    z: Vec<f64>,
    /// [X⁺; U], nz × K.
    zn: Vec<f64>,
    /// X⁺ = [Φ Γ]·Z, n × K.
    xn: Vec<f64>,
    /// Dense output rows, nd × K.
    yd: Vec<f64>,
    /// Last finite outputs, ny × K.
    y: Vec<f64>,
    /// Scratch outputs, ny × K.
    yn: Vec<f64>,
    /// Per run: advanced this step (valid input, not diverged).
    live: Vec<bool>,
    diverged: Vec<bool>,
    steps: u64,
}

impl BatchPlant {
    /// K runs of `plant`'s model, each starting from `plant`'s current state and held command,
    /// stepped with `plant`'s kernel.
    pub fn new(plant: &DiscretePlant, k: usize) -> Self {
        let (kernel, g, out_map, clamps, trim, max_norm_sq, z0, y0) = plant.parts();
        let (n, nc, ng, ny) = (plant.n_states(), plant.n_inputs(), plant.gusts().len(), plant.n_outputs());
        let nd = out_map.dense_rows.len();
        let rep = |v: &[f64]| -> Vec<f64> { (0..k).flat_map(|_| v.iter().copied()).collect() };
        Self {
            kernel,
            n,
            nc,
            ng,
            ny,
            k,
            g: g.to_vec(),
            out_map: out_map.clone(),
            clamps: clamps.to_vec(),
            trim: trim.to_vec(),
            max_norm_sq,
            z: rep(z0),
            zn: rep(z0),
            xn: vec![0.0; n * k],
            yd: vec![0.0; nd * k],
            y: rep(y0),
            yn: rep(y0),
            live: vec![false; k],
            diverged: vec![plant.is_diverged(); k],
            steps: 0,
        }
    }

    /// Advances every run one step. `u_cmd`: absolute surface commands, n_inputs × K
    /// (column-major: run k's commands at k·n_inputs); `gust_rate`: gust rates, n_gusts × K, or
    /// empty (0); `y`: the outputs, n_outputs × K; `outcomes`: one per run, as
    /// [`DiscretePlant::step_with_gust`] would return for that run. A run that is diverged or
    /// whose input is invalid is not advanced and gets its last finite outputs. Allocation-free.
    // The loops index six column blocks by the run number; an iterator per block would hide that.
    #[allow(clippy::needless_range_loop)]
    pub fn step(&mut self, u_cmd: &[f64], gust_rate: &[f64], y: &mut [f64], outcomes: &mut [StepOutcome]) {
        let (n, nc, ng, ny, k) = (self.n, self.nc, self.ng, self.ny, self.k);
        let nz = n + nc + ng;
        assert_eq!(u_cmd.len(), nc * k, "command block length");
        assert!(gust_rate.is_empty() || gust_rate.len() == ng * k, "gust block length");
        assert_eq!(y.len(), ny * k, "output block length");
        assert_eq!(outcomes.len(), k, "outcomes length");
        for (c, outcome) in outcomes.iter_mut().enumerate() {
            let u = &u_cmd[c * nc..(c + 1) * nc];
            let gr: &[f64] = if gust_rate.is_empty() { &[] } else { &gust_rate[c * ng..(c + 1) * ng] };
            self.live[c] = false;
            if self.diverged[c] {
                *outcome = StepOutcome::Diverged;
                continue;
            }
            if u.iter().chain(gr).any(|v| !v.is_finite()) {
                *outcome = StepOutcome::InvalidInput;
                continue;
            }
            let zc = &mut self.z[c * nz + n..(c + 1) * nz];
            let (zu, zg) = zc.split_at_mut(nc);
            for ((zu, &uc), &t) in zu.iter_mut().zip(u).zip(&self.trim) {
                *zu = uc - t;
            }
            if gr.is_empty() {
                zg.fill(0.0);
            } else {
                zg.copy_from_slice(gr);
            }
            self.live[c] = true;
        }
        self.kernel.gemm(&mut self.xn, &self.g, &self.z, k);
        for c in 0..k {
            let zn = &mut self.zn[c * nz..(c + 1) * nz];
            let z = &self.z[c * nz..(c + 1) * nz];
            if !self.live[c] {
                zn.copy_from_slice(z);
                continue;
            }
            let (xn, un) = zn.split_at_mut(n);
            xn.copy_from_slice(&self.xn[c * n..(c + 1) * n]);
            un.copy_from_slice(&z[n..]);
            let mut saturated = false;
            for cl in &self.clamps {
                saturated |= cl.apply(xn);
            }
            // the single plant's divergence test (the same ‖x⁺‖², the same order)
            if state_diverged(xn, self.max_norm_sq) {
                self.diverged[c] = true;
                self.live[c] = false;
                outcomes[c] = StepOutcome::Diverged;
                zn.copy_from_slice(z);
                continue;
            }
            outcomes[c] = if saturated { StepOutcome::Saturated } else { StepOutcome::Ok };
        }
        let nd = self.out_map.dense_rows.len();
        self.kernel.gemm(&mut self.yd, &self.out_map.hd, &self.zn, k);
        let m = &self.out_map;
        for c in 0..k {
            let yc = &mut y[c * ny..(c + 1) * ny];
            if !self.live[c] {
                yc.copy_from_slice(&self.y[c * ny..(c + 1) * ny]);
                continue;
            }
            let yn = &mut self.yn[c * ny..(c + 1) * ny];
            let zn = &self.zn[c * nz..(c + 1) * nz];
            OutputMap::finish(&m.dense_rows, &m.sel, &m.offsets, &m.totals, &self.yd[c * nd..(c + 1) * nd], zn, yn);
            if yn.iter().any(|v| !v.is_finite()) {
                self.diverged[c] = true;
                outcomes[c] = StepOutcome::Diverged;
                yc.copy_from_slice(&self.y[c * ny..(c + 1) * ny]);
                continue;
            }
            self.z[c * nz..(c + 1) * nz].copy_from_slice(zn);
            self.y[c * ny..(c + 1) * ny].copy_from_slice(yn);
            yc.copy_from_slice(yn);
        }
        self.steps += 1;
    }

    /// Number of runs K.
    pub fn runs(&self) -> usize {
        self.k
    }
    /// State x of run `k` (perturbation; actuator states first).
    pub fn state(&self, k: usize) -> &[f64] {
        let nz = self.n + self.nc + self.ng;
        &self.z[k * nz..k * nz + self.n]
    }
    /// Last finite outputs of run `k`.
    pub fn outputs(&self, k: usize) -> &[f64] {
        &self.y[k * self.ny..(k + 1) * self.ny]
    }
    pub fn is_diverged(&self, k: usize) -> bool {
        self.diverged[k]
    }
    /// Batched steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The kernel of the products (the plant's).
    pub fn kernel(&self) -> KernelKind {
        self.kernel.kind()
    }
}
