//! The plant's mat-vec kernels, out = A z for a column-major A, and the run-time choice among
//! them.
//!
//! Owns: the baseline kernel (portable, fixed summation order, what every build can run), the
//! x86-64 SIMD kernels (AVX2 + FMA, AVX-512F), the CPU feature detection that picks one, the
//! `AEROPLANT_KERNEL` override and the rounding bound the kernels agree to; and each kernel's
//! batched product for K runs ([`GemvKernel::gemm`] over a [`PackedMatrix`]: runs in the SIMD
//! lanes, each run bit for bit the kernel's own mat-vec). The choice is made
//! once, when a plant is built ([`GemvKernel::from_env`]); a step calls the stored function
//! pointer and never detects, reads the environment or allocates.
//!
//! # Choice
//!
//! [`KernelKind::best`] is the fastest kernel the CPU runs, measured with `bench_plant`
//! (`--step-only`): AVX-512F if detected (its 32 registers hold up to 192 rows, so a plant of
//! n ≈ 140 reads [Φ Γ] as one front-to-back stream), else AVX2 + FMA (16 registers: blocks of
//! 32 rows), else the baseline. The baseline loop compiled under `avx2,fma` (LLVM's own
//! vectorisation) was measured too and is slower than the intrinsics kernels. Non-x86-64 builds
//! only have the baseline. `AEROPLANT_KERNEL=baseline|avx2|avx512|auto` (read at plant build)
//! forces one; a kernel the CPU lacks falls back to `auto`.
//!
//! # Rounding
//!
//! The baseline sums each row as ((a0 z0 + a1 z1) + (a2 z2 + a3 z3)) per four columns; the SIMD
//! kernels keep one fused multiply-add chain per row over the columns in order. Both are fixed
//! orders (bit-reproducible on one machine), but they differ from each other. Each is within
//! γ_m Σ_j |a_ij z_j| of the exact row sum (m columns, γ_m = m u / (1 − m u), u = ε/2: the
//! standard bound for any order of a length-m dot product, with or without FMA), so two kernels
//! agree row by row to twice that: [`agreement_bound`].

/// out = A z: `out.len()` rows, `z.len()` columns, `a` column-major.
pub type GemvFn = fn(&mut [f64], &[f64], &[f64]);

/// The environment variable that forces a kernel (read once per plant build).
pub const KERNEL_ENV: &str = "AEROPLANT_KERNEL";

/// The kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelKind {
    /// Portable, four columns per pass (the compiler's baseline vectorisation).
    Baseline,
    /// AVX2 + FMA intrinsics: 4-wide fused chains, 32 rows held in registers.
    Avx2Fma,
    /// AVX-512F intrinsics: 8-wide fused chains, up to 192 rows held in registers (masked tail).
    Avx512,
}

impl KernelKind {
    pub const ALL: [KernelKind; 3] = [KernelKind::Baseline, KernelKind::Avx2Fma, KernelKind::Avx512];

    /// The name `AEROPLANT_KERNEL` takes.
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Baseline => "baseline",
            KernelKind::Avx2Fma => "avx2",
            KernelKind::Avx512 => "avx512",
        }
    }

    /// Whether this CPU runs the kernel.
    pub fn available(self) -> bool {
        match self {
            KernelKind::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx2Fma => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx512 => is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The fastest kernel this CPU runs.
    pub fn best() -> KernelKind {
        [KernelKind::Avx512, KernelKind::Avx2Fma].into_iter().find(|k| k.available()).unwrap_or(KernelKind::Baseline)
    }
}

/// A kernel that is known to run on this CPU (only built through a check), as a function
/// pointer: calling it is a plain indirect call.
#[derive(Clone, Copy)]
pub struct GemvKernel {
    kind: KernelKind,
    f: GemvFn,
}

impl std::fmt::Debug for GemvKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "GemvKernel({})", self.kind.name())
    }
}

impl GemvKernel {
    /// `kind`, if this CPU runs it.
    pub fn new(kind: KernelKind) -> Option<Self> {
        if !kind.available() {
            return None;
        }
        let f: GemvFn = match kind {
            KernelKind::Baseline => gemv_baseline,
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx2Fma => x86::gemv_avx2_fma,
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx512 => x86::gemv_avx512,
            #[cfg(not(target_arch = "x86_64"))]
            _ => return None,
        };
        Some(Self { kind, f })
    }

    /// The baseline kernel (every CPU).
    pub fn baseline() -> Self {
        Self { kind: KernelKind::Baseline, f: gemv_baseline }
    }

    /// The fastest kernel of this CPU.
    pub fn best() -> Self {
        Self::new(KernelKind::best()).unwrap_or_else(Self::baseline)
    }

    /// The kernel `AEROPLANT_KERNEL` names (`baseline`, `avx2`, `avx512`; unset, `auto`, or a
    /// kernel this CPU lacks: [`best`](Self::best)).
    pub fn from_env() -> Self {
        Self::from_name(std::env::var(KERNEL_ENV).ok().as_deref())
    }

    /// The kernel a value of `AEROPLANT_KERNEL` names (see [`from_env`](Self::from_env)).
    pub fn from_name(name: Option<&str>) -> Self {
        let want = name.unwrap_or_default().trim();
        KernelKind::ALL.into_iter().find(|k| k.name() == want).and_then(Self::new).unwrap_or_else(Self::best)
    }

    pub fn kind(&self) -> KernelKind {
        self.kind
    }

    /// out = A z (see [`GemvFn`]). Panics if `a.len() != out.len() * z.len()`.
    #[inline]
    pub fn gemv(&self, out: &mut [f64], a: &[f64], z: &[f64]) {
        (self.f)(out, a, z)
    }
}

/// A matrix A (nr × nz) laid out for [`GemvKernel::gemm`]: for the SIMD kernels, row panels
/// of [`GemvKernel::panel_rows`] rows, each panel column after column (the panel's rows of
/// column j contiguous), so a panel is one front-to-back stream; for the baseline, A as given
/// (column-major). Built once (it allocates), read by every product.
#[derive(Debug, Clone)]
pub struct PackedMatrix {
    kind: KernelKind,
    nr: usize,
    nz: usize,
    data: Vec<f64>,
    /// A as given, for the SIMD kernels' one-run product (the mat-vec); empty for the baseline
    /// (its `data` is A as given).
    colmajor: Vec<f64>,
}

impl PackedMatrix {
    pub fn rows(&self) -> usize {
        self.nr
    }
    pub fn cols(&self) -> usize {
        self.nz
    }
}

impl GemvKernel {
    /// Rows per panel of a [`PackedMatrix`] for this kernel: the rows of one register tile of
    /// [`gemm`](Self::gemm) (AVX-512: 6 rows × 4 registers of 8 runs = 24 accumulators; AVX2:
    /// 4 rows × 3 registers of 4 runs = 12), and the whole matrix for the baseline.
    pub fn panel_rows(&self, nr: usize) -> usize {
        match self.kind {
            KernelKind::Avx512 => 6,
            KernelKind::Avx2Fma => 4,
            KernelKind::Baseline => nr.max(1),
        }
    }

    /// Runs per register tile of [`gemm`](Self::gemm) (the baseline: every run at once).
    pub fn tile_runs(&self) -> usize {
        match self.kind {
            KernelKind::Avx512 => 32,
            KernelKind::Avx2Fma => 12,
            KernelKind::Baseline => usize::MAX,
        }
    }

    /// `a` (column-major, `nr` × `nz`) packed for [`gemm`](Self::gemm). Allocates.
    pub fn pack(&self, a: &[f64], nr: usize, nz: usize) -> PackedMatrix {
        assert_eq!(a.len(), nr * nz, "pack: shape");
        let data = match self.kind {
            KernelKind::Baseline => a.to_vec(),
            _ => {
                let pr = self.panel_rows(nr);
                let mut d = Vec::with_capacity(a.len());
                let mut i0 = 0;
                while i0 < nr {
                    let rows = pr.min(nr - i0);
                    for j in 0..nz {
                        d.extend_from_slice(&a[j * nr + i0..j * nr + i0 + rows]);
                    }
                    i0 += rows;
                }
                d
            }
        };
        let colmajor = if self.kind == KernelKind::Baseline { Vec::new() } else { a.to_vec() };
        PackedMatrix { kind: self.kind, nr, nz, data, colmajor }
    }

    /// OUT = A Z for `k` runs, in the runs-inner layout: `z` is nz × k with element (j, c) at
    /// j·k + c, `out` is nr × k with (i, c) at i·k + c (the k runs of one row side by side).
    /// Element (i, c) is bit for bit [`gemv`](Self::gemv) of run c's column with this kernel:
    /// for the SIMD kernels one fused multiply-add chain over j = 0..nz − 1 in order from 0
    /// (the SIMD lanes are runs, so each lane is the single mat-vec's chain of row i); for the
    /// baseline its ((a0 z0 + a1 z1) + (a2 z2 + a3 z3)) per four columns, then the remainder.
    ///
    /// Blocking (AVX-512): register tiles of 6 rows × 32 runs (24 accumulators, 4 run vectors,
    /// each element of A broadcast from memory into the FMA), a panel of A (6 × nz, 6.9 KB at
    /// n = 140) a sequential stream read once per 32 runs, the tile's 32 runs of Z (36.6 KB at
    /// nz = 143) staying in L1 across the panels; the last run vector is masked when k is not
    /// a multiple of 8. AVX2: 4 rows × 12 runs (12 accumulators), masked tail. Allocation-free.
    pub fn gemm(&self, out: &mut [f64], a: &PackedMatrix, z: &[f64], k: usize) {
        self.gemm_prefix(out, a, z, k, k)
    }

    /// [`gemm`](Self::gemm) over the first `k` of `ld` runs: `z` is nz × ld and `out` nr × ld
    /// (runs inner, row stride `ld`); runs k.. of `out` are not written. Allocation-free.
    pub fn gemm_prefix(&self, out: &mut [f64], a: &PackedMatrix, z: &[f64], ld: usize, k: usize) {
        let (nr, nz) = (a.nr, a.nz);
        assert!(a.kind == self.kind, "gemm: matrix packed for another kernel");
        assert!(k <= ld && out.len() == nr * ld && z.len() == nz * ld, "gemm: shapes");
        if k == 0 || nr == 0 {
            return;
        }
        if ld == 1 {
            // One run: the block is the run's column, and the mat-vec itself is the product
            // (row-wide vectors instead of one lane in eight). `gemv` wants A column-major.
            match self.kind {
                KernelKind::Baseline => self.gemv(out, &a.data, z),
                _ => self.gemv(out, &a.colmajor, z),
            }
            return;
        }
        match self.kind {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a GemvKernel of kind Avx512 is only built after is_x86_feature_detected!
            // ("avx512f"); the shapes were checked above and `a` is packed for this kernel.
            KernelKind::Avx512 => unsafe { x86::gemm_avx512(out, &a.data, z, nr, nz, ld, k) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, after is_x86_feature_detected!("avx2") and ("fma").
            KernelKind::Avx2Fma => unsafe { x86::gemm_avx2(out, &a.data, z, nr, nz, ld, k) },
            _ => gemm_baseline(out, &a.data, z, nr, nz, ld, k),
        }
    }
}

/// The baseline's mat-vec ([`gemv_baseline`]) of each of k runs side by side, in its order: row
/// i of a run is the single kernel's sum (four columns a pass, ((a0 z0 + a1 z1) + (a2 z2 +
/// a3 z3)) added to the row, then the remaining columns one by one). A run at a time, rows in
/// chunks of up to 320 held on the stack (the plant sizes in one chunk), so A is read front to
/// back as the mat-vec reads it.
fn gemm_baseline(out: &mut [f64], a: &[f64], z: &[f64], nr: usize, nz: usize, ld: usize, k: usize) {
    const CHUNK: usize = 320;
    let full = nz / 4 * 4;
    let mut acc = [0.0f64; CHUNK];
    for c in 0..k {
        let zc = |j: usize| z[j * ld + c];
        let mut i0 = 0;
        while i0 < nr {
            let rows = CHUNK.min(nr - i0);
            let acc = &mut acc[..rows];
            acc.fill(0.0);
            let col = |j: usize| &a[j * nr + i0..j * nr + i0 + rows];
            let mut j = 0;
            while j < full {
                let (z0, z1, z2, z3) = (zc(j), zc(j + 1), zc(j + 2), zc(j + 3));
                let (c0, c1, c2, c3) = (col(j), col(j + 1), col(j + 2), col(j + 3));
                for ((((o, &a0), &a1), &a2), &a3) in acc.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
                    *o += (a0 * z0 + a1 * z1) + (a2 * z2 + a3 * z3);
                }
                j += 4;
            }
            for j in full..nz {
                let zj = zc(j);
                for (o, &aij) in acc.iter_mut().zip(col(j)) {
                    *o += aij * zj;
                }
            }
            for (r, &v) in acc.iter().enumerate() {
                out[(i0 + r) * ld + c] = v;
            }
            i0 += rows;
        }
    }
}

/// γ_m = m u / (1 − m u), u = ε/2: the relative bound of a length-m dot product in floating point
/// (any summation order, FMA or not), as a multiple of Σ|a_j z_j|.
pub fn gamma(m: usize) -> f64 {
    let mu = m as f64 * f64::EPSILON / 2.0;
    mu / (1.0 - mu)
}

/// The bound two kernels agree to on row i of out = A z: 2 γ_m Σ_j |a_ij z_j| (each is within
/// γ_m Σ|a_ij z_j| of the exact sum). Written to `bound` (out.len() rows). Allocation-free.
pub fn agreement_bound(bound: &mut [f64], a: &[f64], z: &[f64]) {
    let nr = bound.len();
    assert_eq!(a.len(), nr * z.len(), "agreement_bound: shape");
    bound.fill(0.0);
    for (col, &zj) in a.chunks_exact(nr.max(1)).zip(z) {
        for (b, &aij) in bound.iter_mut().zip(col) {
            *b += (aij * zj).abs();
        }
    }
    let g = 2.0 * gamma(z.len());
    for b in bound.iter_mut() {
        // the sum of |a z| is itself rounded (relative γ_m); one more γ covers it
        *b *= g * (1.0 + gamma(z.len()));
    }
}

/// out = A z for a column-major `A` (out.len() rows, z.len() columns). Four columns per pass
/// (fewer loads/stores of `out`), the inner loop is a straight zip the compiler vectorises.
/// The summation order is fixed, so results are bit-reproducible.
#[inline]
pub fn gemv_baseline(out: &mut [f64], a: &[f64], z: &[f64]) {
    let nr = out.len();
    assert_eq!(a.len(), nr * z.len(), "gemv: shape");
    out.fill(0.0);
    if nr == 0 {
        return;
    }
    let mut cols = a.chunks_exact(4 * nr);
    let mut zs = z.chunks_exact(4);
    for (blk, zz) in (&mut cols).zip(&mut zs) {
        let (c0, r) = blk.split_at(nr);
        let (c1, r) = r.split_at(nr);
        let (c2, c3) = r.split_at(nr);
        let (z0, z1, z2, z3) = (zz[0], zz[1], zz[2], zz[3]);
        for ((((o, &a0), &a1), &a2), &a3) in out.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *o += (a0 * z0 + a1 * z1) + (a2 * z2 + a3 * z3);
        }
    }
    for (col, &zj) in cols.remainder().chunks_exact(nr).zip(zs.remainder()) {
        for (o, &aij) in out.iter_mut().zip(col) {
            *o += aij * zj;
        }
    }
}

/// Row i of out = A z as one fused chain over the columns in order (what the SIMD kernels
/// compute for every row; their tail rows use it).
#[inline(always)]
fn fused_row(a: &[f64], nr: usize, i: usize, z: &[f64]) -> f64 {
    let mut acc = 0.0f64;
    for (j, &zj) in z.iter().enumerate() {
        acc = a[j * nr + i].mul_add(zj, acc);
    }
    acc
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::fused_row;

    /// Safe entry: only reachable through [`super::GemvKernel::new`], which checked avx2 + fma.
    pub(super) fn gemv_avx2_fma(out: &mut [f64], a: &[f64], z: &[f64]) {
        assert_eq!(a.len(), out.len() * z.len(), "gemv: shape");
        // SAFETY: this function pointer is only handed out by GemvKernel::new after
        // is_x86_feature_detected!("avx2") and ("fma"); the shape was checked above.
        unsafe { avx2_fma(out, a, z) }
    }

    /// Safe entry: only reachable through [`super::GemvKernel::new`], which checked avx512f.
    pub(super) fn gemv_avx512(out: &mut [f64], a: &[f64], z: &[f64]) {
        assert_eq!(a.len(), out.len() * z.len(), "gemv: shape");
        // SAFETY: as above, after is_x86_feature_detected!("avx512f"); shape checked.
        unsafe { avx512(out, a, z) }
    }

    /// R registers of 4 rows each, one fused chain per lane over all columns.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn block_avx2<const R: usize>(out: &mut [f64], a: &[f64], nr: usize, i0: usize, z: &[f64]) {
        let mut acc = [_mm256_setzero_pd(); R];
        let p = a.as_ptr();
        for (j, &zj) in z.iter().enumerate() {
            let zb = _mm256_set1_pd(zj);
            // SAFETY: i0 + 4R ≤ nr (caller), j < z.len(), a.len() = nr·z.len(): every load of
            // 4 doubles at j·nr + i0 + 4r is inside `a`; loadu has no alignment requirement.
            let col = unsafe { p.add(j * nr + i0) };
            for (r, acc_r) in acc.iter_mut().enumerate() {
                // SAFETY: see above.
                let v = unsafe { _mm256_loadu_pd(col.add(4 * r)) };
                *acc_r = _mm256_fmadd_pd(v, zb, *acc_r);
            }
        }
        let o = out[i0..i0 + 4 * R].as_mut_ptr();
        for (r, acc_r) in acc.iter().enumerate() {
            // SAFETY: out[i0 .. i0 + 4R] exists (the slice above bounds-checked it).
            unsafe { _mm256_storeu_pd(o.add(4 * r), *acc_r) };
        }
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn avx2_fma(out: &mut [f64], a: &[f64], z: &[f64]) {
        let nr = out.len();
        let mut i = 0;
        while i + 32 <= nr {
            // SAFETY: i + 32 ≤ nr; avx2 + fma enabled in this function (caller checked).
            unsafe { block_avx2::<8>(out, a, nr, i, z) };
            i += 32;
        }
        while i + 8 <= nr {
            // SAFETY: i + 8 ≤ nr.
            unsafe { block_avx2::<2>(out, a, nr, i, z) };
            i += 8;
        }
        while i + 4 <= nr {
            // SAFETY: i + 4 ≤ nr.
            unsafe { block_avx2::<1>(out, a, nr, i, z) };
            i += 4;
        }
        for (k, o) in out.iter_mut().enumerate().skip(i) {
            *o = fused_row(a, nr, k, z);
        }
    }

    /// R registers of 8 rows each (the last one masked to `last` rows, 1..=8), one fused
    /// chain per lane over all columns. With R up to 24 a block covers up to 192 rows: the
    /// columns are then read front to back once, a pure stream.
    #[target_feature(enable = "avx512f")]
    unsafe fn block_avx512<const R: usize>(out: &mut [f64], a: &[f64], nr: usize, i0: usize, last: usize, z: &[f64]) {
        debug_assert!((1..=8).contains(&last) && i0 + 8 * (R - 1) + last <= nr);
        let mask: __mmask8 = (((1u16 << last) - 1) & 0xff) as u8;
        let mut acc = [_mm512_setzero_pd(); R];
        let p = a.as_ptr();
        for (j, &zj) in z.iter().enumerate() {
            let zb = _mm512_set1_pd(zj);
            // SAFETY: i0 + 8(R−1) + last ≤ nr (caller), j < z.len(), a.len() = nr·z.len(): the
            // R − 1 full loads of 8 doubles at j·nr + i0 + 8r and the masked last load (only its
            // `last` lanes are read) are inside `a`; loadu has no alignment requirement.
            let col = unsafe { p.add(j * nr + i0) };
            for (r, acc_r) in acc.iter_mut().enumerate().take(R - 1) {
                // SAFETY: see above.
                let v = unsafe { _mm512_loadu_pd(col.add(8 * r)) };
                *acc_r = _mm512_fmadd_pd(v, zb, *acc_r);
            }
            // SAFETY: see above (masked-off lanes are not accessed).
            let v = unsafe { _mm512_maskz_loadu_pd(mask, col.add(8 * (R - 1))) };
            acc[R - 1] = _mm512_fmadd_pd(v, zb, acc[R - 1]);
        }
        let o = out[i0..i0 + 8 * (R - 1) + last].as_mut_ptr();
        for (r, acc_r) in acc.iter().enumerate().take(R - 1) {
            // SAFETY: out[i0 .. i0 + 8(R−1) + last] exists (the slice above bounds-checked it).
            unsafe { _mm512_storeu_pd(o.add(8 * r), *acc_r) };
        }
        // SAFETY: as above; only the `last` unmasked lanes are written.
        unsafe { _mm512_mask_storeu_pd(o.add(8 * (R - 1)), mask, acc[R - 1]) };
    }

    /// A tile of R rows (a packed panel of R rows at `ap`) × C vectors of 8 runs from run c0
    /// (the last vector masked to `last` runs, 1..=8): each lane one fused chain over the
    /// columns of A in order from 0, as [`block_avx512`] computes each row.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn tile_avx512<const R: usize, const C: usize>(
        out: &mut [f64],
        ap: &[f64],
        z: &[f64],
        nz: usize,
        ld: usize,
        i0: usize,
        c0: usize,
        last: usize,
    ) {
        debug_assert!((1..=8).contains(&last) && c0 + 8 * (C - 1) + last <= ld && ap.len() >= R * nz);
        debug_assert!(z.len() == nz * ld && out.len() >= (i0 + R) * ld);
        let mask: __mmask8 = (((1u16 << last) - 1) & 0xff) as u8;
        let mut acc = [[_mm512_setzero_pd(); C]; R];
        let (pa, pz) = (ap.as_ptr(), z.as_ptr());
        for j in 0..nz {
            // SAFETY: j < nz and c0 + 8(C−1) + last ≤ ld: the C − 1 full loads of 8 runs at
            // j·ld + c0 + 8c and the masked last one (only `last` lanes read) are inside `z`
            // (nz·ld); the panel holds R·nz values (debug-asserted, the caller's packing).
            let zr = unsafe { pz.add(j * ld + c0) };
            let mut zv = [_mm512_setzero_pd(); C];
            for (c, v) in zv.iter_mut().enumerate().take(C - 1) {
                // SAFETY: see above.
                *v = unsafe { _mm512_loadu_pd(zr.add(8 * c)) };
            }
            // SAFETY: see above (masked-off lanes are not accessed).
            zv[C - 1] = unsafe { _mm512_maskz_loadu_pd(mask, zr.add(8 * (C - 1))) };
            for (r, acc_r) in acc.iter_mut().enumerate() {
                // SAFETY: j·R + r < R·nz ≤ ap.len().
                let b = _mm512_set1_pd(unsafe { *pa.add(j * R + r) });
                for (acc_rc, v) in acc_r.iter_mut().zip(&zv) {
                    *acc_rc = _mm512_fmadd_pd(b, *v, *acc_rc);
                }
            }
        }
        for (r, acc_r) in acc.iter().enumerate() {
            let base = (i0 + r) * ld + c0;
            let o = out[base..base + 8 * (C - 1) + last].as_mut_ptr();
            for (c, v) in acc_r.iter().enumerate().take(C - 1) {
                // SAFETY: the slice above holds 8(C−1) + last elements.
                unsafe { _mm512_storeu_pd(o.add(8 * c), *v) };
            }
            // SAFETY: as above; only the `last` unmasked lanes are written.
            unsafe { _mm512_mask_storeu_pd(o.add(8 * (C - 1)), mask, acc_r[C - 1]) };
        }
    }

    /// OUT (nr × k, runs inner) = A (packed in panels of 6 rows) Z (nz × k, runs inner): tiles
    /// of 32 runs, and within a tile every panel of A in turn.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn gemm_avx512(out: &mut [f64], a: &[f64], z: &[f64], nr: usize, nz: usize, ld: usize, k: usize) {
        let mut c0 = 0;
        while c0 < k {
            let runs = (k - c0).min(32);
            let vecs = runs.div_ceil(8);
            let last = runs - 8 * (vecs - 1);
            let mut i0 = 0;
            while i0 < nr {
                let rows = (nr - i0).min(6);
                let ap = &a[i0 * nz..(i0 + rows) * nz];
                macro_rules! go {
                    ($(($r:literal, $c:literal))*) => {
                        match (rows, vecs) {
                            // SAFETY: i0 + rows ≤ nr, c0 + runs ≤ k ≤ ld, the panel of `rows` rows
                            // is `ap`; shapes checked by the caller; avx512f enabled here.
                            $(($r, $c) => unsafe { tile_avx512::<$r, $c>(out, ap, z, nz, ld, i0, c0, last) },)*
                            _ => unreachable!(),
                        }
                    };
                }
                go!((1, 1)(1, 2)(1, 3)(1, 4)(2, 1)(2, 2)(2, 3)(2, 4)(3, 1)(3, 2)(3, 3)(3, 4)(4, 1)(4, 2)(4, 3)(4, 4)(
                    5, 1
                )(5, 2)(5, 3)(5, 4)(6, 1)(6, 2)(6, 3)(6, 4));
                i0 += rows;
            }
            c0 += runs;
        }
    }

    /// The AVX2 tile: R rows × C vectors of 4 runs (the last masked to `last` runs, 1..=4), each
    /// lane one fused chain over the columns in order from 0, as [`block_avx2`] computes a row.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn tile_avx2<const R: usize, const C: usize>(
        out: &mut [f64],
        ap: &[f64],
        z: &[f64],
        nz: usize,
        ld: usize,
        i0: usize,
        c0: usize,
        last: usize,
    ) {
        debug_assert!((1..=4).contains(&last) && c0 + 4 * (C - 1) + last <= ld && ap.len() >= R * nz);
        debug_assert!(z.len() == nz * ld && out.len() >= (i0 + R) * ld);
        let lanes: [i64; 4] = std::array::from_fn(|l| if l < last { -1 } else { 0 });
        // SAFETY: reads 4 i64 from a local array.
        let mask = unsafe { _mm256_loadu_si256(lanes.as_ptr().cast()) };
        let mut acc = [[_mm256_setzero_pd(); C]; R];
        let (pa, pz) = (ap.as_ptr(), z.as_ptr());
        for j in 0..nz {
            // SAFETY: j < nz, c0 + 4(C−1) + last ≤ ld: the full loads and the masked last one
            // (masked-off lanes are not accessed) are inside `z`; the panel holds R·nz values.
            let zr = unsafe { pz.add(j * ld + c0) };
            let mut zv = [_mm256_setzero_pd(); C];
            for (c, v) in zv.iter_mut().enumerate().take(C - 1) {
                // SAFETY: see above.
                *v = unsafe { _mm256_loadu_pd(zr.add(4 * c)) };
            }
            // SAFETY: see above.
            zv[C - 1] = unsafe { _mm256_maskload_pd(zr.add(4 * (C - 1)), mask) };
            for (r, acc_r) in acc.iter_mut().enumerate() {
                // SAFETY: j·R + r < R·nz ≤ ap.len().
                let b = _mm256_set1_pd(unsafe { *pa.add(j * R + r) });
                for (acc_rc, v) in acc_r.iter_mut().zip(&zv) {
                    *acc_rc = _mm256_fmadd_pd(b, *v, *acc_rc);
                }
            }
        }
        for (r, acc_r) in acc.iter().enumerate() {
            let base = (i0 + r) * ld + c0;
            let o = out[base..base + 4 * (C - 1) + last].as_mut_ptr();
            for (c, v) in acc_r.iter().enumerate().take(C - 1) {
                // SAFETY: the slice above holds 4(C−1) + last elements.
                unsafe { _mm256_storeu_pd(o.add(4 * c), *v) };
            }
            // SAFETY: as above; only the `last` unmasked lanes are written.
            unsafe { _mm256_maskstore_pd(o.add(4 * (C - 1)), mask, acc_r[C - 1]) };
        }
    }

    /// OUT = A Z as [`gemm_avx512`], with AVX2 tiles of 4 rows × 12 runs.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn gemm_avx2(out: &mut [f64], a: &[f64], z: &[f64], nr: usize, nz: usize, ld: usize, k: usize) {
        let mut c0 = 0;
        while c0 < k {
            let runs = (k - c0).min(12);
            let vecs = runs.div_ceil(4);
            let last = runs - 4 * (vecs - 1);
            let mut i0 = 0;
            while i0 < nr {
                let rows = (nr - i0).min(4);
                let ap = &a[i0 * nz..(i0 + rows) * nz];
                macro_rules! go {
                    ($(($r:literal, $c:literal))*) => {
                        match (rows, vecs) {
                            // SAFETY: i0 + rows ≤ nr, c0 + runs ≤ k ≤ ld, the panel of `rows` rows
                            // is `ap`; avx2 + fma enabled here.
                            $(($r, $c) => unsafe { tile_avx2::<$r, $c>(out, ap, z, nz, ld, i0, c0, last) },)*
                            _ => unreachable!(),
                        }
                    };
                }
                go!((1, 1)(1, 2)(1, 3)(2, 1)(2, 2)(2, 3)(3, 1)(3, 2)(3, 3)(4, 1)(4, 2)(4, 3));
                i0 += rows;
            }
            c0 += runs;
        }
    }

    /// Rows in blocks of up to 24 registers (192 rows; the plant's n ≈ 140 is one block).
    #[target_feature(enable = "avx512f")]
    unsafe fn avx512(out: &mut [f64], a: &[f64], z: &[f64]) {
        let nr = out.len();
        let mut i = 0;
        while i < nr {
            let rows = (nr - i).min(192);
            let regs = rows.div_ceil(8);
            let last = rows - 8 * (regs - 1);
            macro_rules! go {
                ($($r:literal)*) => {
                    match regs {
                        // SAFETY: i + 8(regs−1) + last = i + rows ≤ nr; avx512f enabled here
                        // (caller checked).
                        $($r => unsafe { block_avx512::<$r>(out, a, nr, i, last, z) },)*
                        _ => unreachable!(),
                    }
                };
            }
            go!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24);
            i += rows;
        }
    }
}
