//! The plant's mat-vec kernels, out = A z for a column-major A, and the run-time choice among
//! them.
//!
//! Owns: the baseline kernel (portable, fixed summation order, what every build can run), the
//! x86-64 SIMD kernels (AVX2 + FMA, AVX-512F), the CPU feature detection that picks one, the
//! `AEROPLANT_KERNEL` override and the rounding bound the kernels agree to. The choice is made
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

impl GemvKernel {
    /// OUT = A Z for `k` columns: `out` is nr × k, `z` is nz × k, `a` is nr × nz, all
    /// column-major (nr = out.len() / k, nz = z.len() / k). Column c of OUT is bit for bit
    /// [`gemv`](Self::gemv) of column c of Z (the same fused chain per row, in the same order),
    /// so a batched plant and the single plant with this kernel agree exactly. The AVX-512
    /// kernel reads each block of A once per four columns of Z (48 rows × 4 columns of
    /// accumulators); the others run one mat-vec per column. Allocation-free.
    pub fn gemm(&self, out: &mut [f64], a: &[f64], z: &[f64], k: usize) {
        if k == 0 {
            return;
        }
        let (nr, nz) = (out.len() / k, z.len() / k);
        assert!(out.len() == nr * k && z.len() == nz * k && a.len() == nr * nz, "gemm: shapes");
        if nr == 0 {
            return;
        }
        match self.kind {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a GemvKernel of kind Avx512 is only built after is_x86_feature_detected!
            // ("avx512f"); the shapes were checked above.
            KernelKind::Avx512 => unsafe { x86::gemm_avx512(out, a, z, nr, nz, k) },
            _ => {
                if nz == 0 {
                    out.fill(0.0);
                    return;
                }
                for (o, zc) in out.chunks_exact_mut(nr).zip(z.chunks_exact(nz)) {
                    self.gemv(o, a, zc);
                }
            }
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

    /// R registers of 8 rows (the last masked to `last` rows) times C columns of Z: each element a
    /// fused chain over the columns of A in order, as [`block_avx512`] computes it.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_block_avx512<const R: usize, const C: usize>(
        out: &mut [f64],
        a: &[f64],
        z: &[f64],
        nr: usize,
        nz: usize,
        i0: usize,
        last: usize,
        k0: usize,
    ) {
        debug_assert!((1..=8).contains(&last) && i0 + 8 * (R - 1) + last <= nr);
        let mask: __mmask8 = (((1u16 << last) - 1) & 0xff) as u8;
        let mut acc = [[_mm512_setzero_pd(); R]; C];
        let p = a.as_ptr();
        let zc: [&[f64]; C] = std::array::from_fn(|c| &z[(k0 + c) * nz..(k0 + c + 1) * nz]);
        for j in 0..nz {
            // SAFETY: i0 + 8(R−1) + last ≤ nr (caller), j < nz, a.len() = nr·nz: the full loads
            // and the masked last load (only `last` lanes read) are inside `a`.
            let col = unsafe { p.add(j * nr + i0) };
            let mut v = [_mm512_setzero_pd(); R];
            for (r, vr) in v.iter_mut().enumerate().take(R - 1) {
                // SAFETY: see above.
                *vr = unsafe { _mm512_loadu_pd(col.add(8 * r)) };
            }
            // SAFETY: see above.
            v[R - 1] = unsafe { _mm512_maskz_loadu_pd(mask, col.add(8 * (R - 1))) };
            for (acc_c, zcc) in acc.iter_mut().zip(&zc) {
                let zb = _mm512_set1_pd(zcc[j]);
                for (acc_r, vr) in acc_c.iter_mut().zip(&v) {
                    *acc_r = _mm512_fmadd_pd(*vr, zb, *acc_r);
                }
            }
        }
        for (c, acc_c) in acc.iter().enumerate() {
            let base = (k0 + c) * nr + i0;
            let o = out[base..base + 8 * (R - 1) + last].as_mut_ptr();
            for (r, acc_r) in acc_c.iter().enumerate().take(R - 1) {
                // SAFETY: the slice above holds 8(R−1) + last elements.
                unsafe { _mm512_storeu_pd(o.add(8 * r), *acc_r) };
            }
            // SAFETY: as above; only the `last` unmasked lanes are written.
            unsafe { _mm512_mask_storeu_pd(o.add(8 * (R - 1)), mask, acc_c[R - 1]) };
        }
    }

    /// OUT (nr × k) = A (nr × nz) Z (nz × k): row blocks of 48, column groups of 4.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm_avx512(out: &mut [f64], a: &[f64], z: &[f64], nr: usize, nz: usize, k: usize) {
        let mut i = 0;
        while i < nr {
            let rows = (nr - i).min(48);
            let regs = rows.div_ceil(8);
            let last = rows - 8 * (regs - 1);
            let mut k0 = 0;
            while k0 < k {
                let cols = (k - k0).min(4);
                macro_rules! go {
                    ($(($r:literal, $c:literal))*) => {
                        match (regs, cols) {
                            // SAFETY: i + rows ≤ nr, k0 + cols ≤ k, shapes checked by the caller;
                            // avx512f enabled here.
                            $(($r, $c) => unsafe { gemm_block_avx512::<$r, $c>(out, a, z, nr, nz, i, last, k0) },)*
                            _ => unreachable!(),
                        }
                    };
                }
                go!((1, 1)(1, 2)(1, 3)(1, 4)(2, 1)(2, 2)(2, 3)(2, 4)(3, 1)(3, 2)(3, 3)(3, 4)(4, 1)(4, 2)(4, 3)(4, 4)(
                    5, 1
                )(5, 2)(5, 3)(5, 4)(6, 1)(6, 2)(6, 3)(6, 4));
                k0 += cols;
            }
            i += rows;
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
