//! [`BatchPlant`]: K independent runs of one discrete model stepped together, for campaigns of
//! many runs of the same plant.
//!
//! Owns the batched step and the runs' slots, nothing else: the matrices, clamps, trim,
//! divergence bound and the mat-vec kernel are the [`DiscretePlant`]'s it is built from. The
//! states are an (n + m) × K block [X; U] stored runs-inner (entry j of run c at j·K + c, so the
//! K runs of one row sit side by side), one matrix–matrix product [Φ Γ]·[X; U] per step, the same
//! actuator clamps and divergence guard per run, then one product of the dense rows of [C D]
//! with [X⁺; U] and the per-run output map.
//!
//! # Results
//!
//! The product is [`GemvKernel::gemm`](super::kernels::GemvKernel::gemm), whose entry (i, c) is
//! bit for bit the plant's own mat-vec of run c (same fused chain per row, same order), and the
//! clamps, the divergence test and the output map are the single plant's, so every run equals
//! the single [`DiscretePlant`] stepped with the same inputs, exactly; against a plant with
//! another kernel (e.g. `AEROPLANT_KERNEL=baseline`) the bound of [`super::kernels`] holds.
//! nalgebra's `gemm` is not used: it goes to `matrixmultiply`, which allocates its packing
//! buffers on every call and sums in its own order.
//!
//! # Slots
//!
//! A run's slot can be given another run between steps ([`BatchPlant::load`]: the state of a
//! plant of the same model) or parked ([`BatchPlant::park`]: not stepped, until loaded again),
//! so a campaign keeps K runs going and refills a slot when its run ends. The products cover
//! the slots up to the last one not parked.
//!
//! The step allocates nothing, reads no clock and does no I/O.

use super::actuator::ActuatorClamp;
use super::discrete::{diverged_by_parts, DiscretePlant, OutputMap, StepOutcome};
use super::kernels::{GemvKernel, KernelKind, PackedMatrix};

/// K runs of one discrete plant, stepped together (see the module doc).
#[derive(Debug, Clone)]
pub struct BatchPlant {
    kernel: GemvKernel,
    n: usize,
    nc: usize,
    ng: usize,
    ny: usize,
    k: usize,
    /// [Φ | Γ], packed for the kernel.
    g: PackedMatrix,
    /// The dense rows of [C | D], packed for the kernel.
    hd: PackedMatrix,
    out_map: OutputMap,
    clamps: Vec<ActuatorClamp>,
    trim: Vec<f64>,
    max_norm_sq: f64,
    /// [X; U], nz × K, runs inner.
    z: Vec<f64>,
    /// [X⁺; U], nz × K, runs inner (the product writes X⁺ into its first n rows).
    zn: Vec<f64>,
    /// Dense output rows, nd × K, runs inner.
    yd: Vec<f64>,
    /// The eight partial sums of ‖x⁺‖² of every run, 8 × K, runs inner.
    parts: Vec<f64>,
    /// Last finite outputs, ny × K, one run after the other.
    y: Vec<f64>,
    /// Per run: advanced this step (valid input, not diverged, not parked).
    live: Vec<bool>,
    diverged: Vec<bool>,
    parked: Vec<bool>,
    steps: u64,
}

impl BatchPlant {
    /// K runs of `plant`'s model, each starting from `plant`'s current state and held command,
    /// stepped with `plant`'s kernel. Allocates (once).
    pub fn new(plant: &DiscretePlant, k: usize) -> Self {
        let (kernel, g, out_map, clamps, trim, max_norm_sq, z0, y0) = plant.parts();
        let (n, nc, ng, ny) = (plant.n_states(), plant.n_inputs(), plant.gusts().len(), plant.n_outputs());
        let nz = z0.len();
        let nd = out_map.dense_rows.len();
        let mut b = Self {
            kernel,
            n,
            nc,
            ng,
            ny,
            k,
            g: kernel.pack(g, n, nz),
            hd: kernel.pack(&out_map.hd, nd, nz),
            out_map: out_map.clone(),
            clamps: clamps.to_vec(),
            trim: trim.to_vec(),
            max_norm_sq,
            z: vec![0.0; nz * k],
            zn: vec![0.0; nz * k],
            yd: vec![0.0; nd * k],
            parts: vec![0.0; 8 * k],
            y: (0..k).flat_map(|_| y0.iter().copied()).collect(),
            live: vec![false; k],
            diverged: vec![plant.is_diverged(); k],
            parked: vec![false; k],
            steps: 0,
        };
        for c in 0..k {
            b.set_column(c, z0);
        }
        b
    }

    fn nz(&self) -> usize {
        self.n + self.nc + self.ng
    }

    fn set_column(&mut self, c: usize, z: &[f64]) {
        let k = self.k;
        for (j, &v) in z.iter().enumerate() {
            self.z[j * k + c] = v;
        }
    }

    /// Puts `plant`'s current state, held command, outputs and divergence into slot `c` (and
    /// unparks it): the slot then steps as `plant` would. `plant` must be of this batch's
    /// model (a clone of the plant it was built from, e.g. with its own gust angles set).
    /// Allocation-free.
    pub fn load(&mut self, c: usize, plant: &DiscretePlant) {
        let (kernel, g, _, _, _, _, z0, y0) = plant.parts();
        assert!(
            kernel.kind() == self.kernel.kind() && z0.len() == self.nz() && y0.len() == self.ny,
            "load: a plant of another model or kernel"
        );
        debug_assert_eq!(g.len(), self.g.rows() * self.g.cols());
        self.set_column(c, z0);
        self.y[c * self.ny..(c + 1) * self.ny].copy_from_slice(y0);
        self.diverged[c] = plant.is_diverged();
        self.parked[c] = false;
    }

    /// Parks slot `c`: it is not stepped (its outcome and outputs are not written) until it is
    /// [`load`](Self::load)ed again.
    pub fn park(&mut self, c: usize) {
        self.parked[c] = true;
    }

    /// Whether slot `c` is parked.
    pub fn is_parked(&self, c: usize) -> bool {
        self.parked[c]
    }

    /// Advances every run one step. `u_cmd`: absolute surface commands, n_inputs × K (run c's
    /// commands at c·n_inputs); `gust_rate`: gust rates, n_gusts × K, or empty (0); `y`: the
    /// outputs, n_outputs × K; `outcomes`: one per run, as [`DiscretePlant::step_with_gust`]
    /// would return for that run. A run that is diverged or whose input is invalid is not
    /// advanced and gets its last finite outputs; a parked run is skipped (its command, outputs
    /// and outcome are not read or written). Allocation-free.
    // The loops index the run blocks by the run number; an iterator per block would hide that.
    #[allow(clippy::needless_range_loop)]
    pub fn step(&mut self, u_cmd: &[f64], gust_rate: &[f64], y: &mut [f64], outcomes: &mut [StepOutcome]) {
        let (n, nc, ng, ny, k) = (self.n, self.nc, self.ng, self.ny, self.k);
        let nz = n + nc + ng;
        assert_eq!(u_cmd.len(), nc * k, "command block length");
        assert!(gust_rate.is_empty() || gust_rate.len() == ng * k, "gust block length");
        assert_eq!(y.len(), ny * k, "output block length");
        assert_eq!(outcomes.len(), k, "outcomes length");
        for c in 0..k {
            self.live[c] = false;
            if self.parked[c] {
                continue;
            }
            let u = &u_cmd[c * nc..(c + 1) * nc];
            let gr: &[f64] = if gust_rate.is_empty() { &[] } else { &gust_rate[c * ng..(c + 1) * ng] };
            if self.diverged[c] {
                outcomes[c] = StepOutcome::Diverged;
                continue;
            }
            if u.iter().chain(gr).any(|v| !v.is_finite()) {
                outcomes[c] = StepOutcome::InvalidInput;
                continue;
            }
            for (q, (&uc, &t)) in u.iter().zip(&self.trim).enumerate() {
                self.z[(n + q) * k + c] = uc - t;
            }
            for q in 0..ng {
                self.z[(n + nc + q) * k + c] = if gr.is_empty() { 0.0 } else { gr[q] };
            }
            self.live[c] = true;
        }
        // The products run over the slots up to the last one in use (a campaign's tail).
        let Some(used) = (0..k).rev().find(|&c| !self.parked[c]).map(|c| c + 1) else {
            return;
        };
        self.product_state(used);
        // X⁺ is in the first n rows of zn; the held inputs follow.
        self.zn[n * k..].copy_from_slice(&self.z[n * k..]);
        for c in 0..used {
            if !self.live[c] {
                continue;
            }
            let mut saturated = false;
            for cl in &self.clamps {
                // The clamp of one actuator reads and writes its (up to three) states only.
                let mut x = [0.0f64; 3];
                for (q, v) in x.iter_mut().enumerate().take(cl.order) {
                    *v = self.zn[(cl.offset + q) * k + c];
                }
                let local = ActuatorClamp { offset: 0, ..*cl };
                saturated |= local.apply(&mut x[..cl.order]);
                for (q, v) in x.iter().enumerate().take(cl.order) {
                    self.zn[(cl.offset + q) * k + c] = *v;
                }
            }
            outcomes[c] = if saturated { StepOutcome::Saturated } else { StepOutcome::Ok };
        }
        // The single plant's divergence test: the same eight partial sums of ‖x⁺‖², in order.
        self.parts.fill(0.0);
        for i in 0..n {
            let p = &mut self.parts[(i % 8) * k..(i % 8) * k + used];
            for (p, &v) in p.iter_mut().zip(&self.zn[i * k..i * k + used]) {
                *p += v * v;
            }
        }
        for c in 0..used {
            if !self.live[c] {
                continue;
            }
            let part: [f64; 8] = std::array::from_fn(|p| self.parts[p * k + c]);
            let zn = &self.zn;
            if diverged_by_parts(&part, self.max_norm_sq, || (0..n).all(|i| zn[i * k + c].is_finite())) {
                self.diverged[c] = true;
                self.live[c] = false;
                outcomes[c] = StepOutcome::Diverged;
            }
        }
        self.product_outputs(used);
        for c in 0..used {
            if self.parked[c] {
                continue;
            }
            let yc = &mut y[c * ny..(c + 1) * ny];
            if !self.live[c] {
                yc.copy_from_slice(&self.y[c * ny..(c + 1) * ny]);
                continue;
            }
            // The outputs go straight to the caller's block; the last finite ones are kept.
            let (yd, zn) = (&self.yd, &self.zn);
            self.out_map.finish(|r| yd[r * k + c], |j| zn[j * k + c], yc);
            let last = &mut self.y[c * ny..(c + 1) * ny];
            if yc.iter().any(|v| !v.is_finite()) {
                self.diverged[c] = true;
                self.live[c] = false;
                outcomes[c] = StepOutcome::Diverged;
                yc.copy_from_slice(last);
                continue;
            }
            last.copy_from_slice(yc);
        }
        // A run not advanced keeps [x; u] as it was (with the command it was given, as the
        // single plant keeps it); the others take [x⁺; u].
        for c in 0..k {
            if !self.live[c] {
                for j in 0..nz {
                    self.zn[j * k + c] = self.z[j * k + c];
                }
            }
        }
        std::mem::swap(&mut self.z, &mut self.zn);
        self.steps += 1;
    }

    /// X⁺ = [Φ Γ]·[X; U] for the first `used` slots (the block's stride stays K).
    fn product_state(&mut self, used: usize) {
        let (n, k) = (self.n, self.k);
        self.kernel.gemm_prefix(&mut self.zn[..n * k], &self.g, &self.z, k, used);
    }

    /// The dense output rows for the first `used` slots.
    fn product_outputs(&mut self, used: usize) {
        self.kernel.gemm_prefix(&mut self.yd, &self.hd, &self.zn, self.k, used);
    }

    /// Number of runs K.
    pub fn runs(&self) -> usize {
        self.k
    }
    /// State x of run `c` (perturbation; actuator states first), entry by entry.
    pub fn state(&self, c: usize) -> impl ExactSizeIterator<Item = f64> + '_ {
        (0..self.n).map(move |i| self.z[i * self.k + c])
    }
    /// Last finite outputs of run `c`.
    pub fn outputs(&self, c: usize) -> &[f64] {
        &self.y[c * self.ny..(c + 1) * self.ny]
    }
    pub fn is_diverged(&self, c: usize) -> bool {
        self.diverged[c]
    }
    /// Batched steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The kernel of the products (the plant's).
    pub fn kernel(&self) -> KernelKind {
        self.kernel.kind()
    }
    /// The shape of one step's two products: (rows of [Φ Γ] = n, dense rows of [C D], columns
    /// n + m); a run's multiply-adds per step are (n + dense rows) × columns.
    pub fn product_shape(&self) -> (usize, usize, usize) {
        (self.g.rows(), self.hd.rows(), self.g.cols())
    }
}
