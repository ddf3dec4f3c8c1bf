//! The floating-point types the networks run in: `f32` for training and inference, `f64` for
//! gradient checks. Matrix products go through nalgebra's `gemm`, which hands dynamic matrices
//! larger than 5 × 5 to matrixmultiply's blocked kernels (runtime AVX/FMA detection).

use nalgebra::{Dyn, MatrixView, MatrixViewMut};

/// A real scalar the networks can run in (`f32` or `f64`).
pub trait Real:
    nalgebra::RealField + Copy + Default + Send + Sync + std::fmt::Debug + 'static
{
    /// Converts from `f64` (rounding for `f32`).
    fn lit(value: f64) -> Self;
    /// Converts to `f64`.
    fn as_f64(self) -> f64;
    /// Whether the value is NaN.
    fn is_nan_value(self) -> bool;
    /// The dot product of two slices of equal length (eight independent accumulators, so it
    /// vectorizes).
    fn dot(a: &[Self], b: &[Self]) -> Self {
        let mut acc = [Self::default(); 8];
        for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
            for k in 0..8 {
                acc[k] += x[k] * y[k];
            }
        }
        let tail = a.len() / 8 * 8;
        for (k, (x, y)) in a[tail..].iter().zip(&b[tail..]).enumerate() {
            acc[k] += *x * *y;
        }
        ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
    }
    /// `tanh` of every element, in place: for `f32` the fast approximation [`fast_tanh`]
    /// (absolute error below 1e-6), for `f64` the exact libm function.
    fn tanh_in_place(values: &mut [Self]);
}

impl Real for f32 {
    fn lit(value: f64) -> Self {
        value as f32
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
    fn is_nan_value(self) -> bool {
        self.is_nan()
    }
    fn tanh_in_place(values: &mut [Self]) {
        for v in values.iter_mut() {
            *v = fast_tanh(*v);
        }
    }
}

impl Real for f64 {
    fn lit(value: f64) -> Self {
        value
    }
    fn as_f64(self) -> f64 {
        self
    }
    fn is_nan_value(self) -> bool {
        self.is_nan()
    }
    fn tanh_in_place(values: &mut [Self]) {
        for v in values.iter_mut() {
            *v = v.tanh();
        }
    }
}

/// `1.5 · 2²³`: adding it rounds an `f32` of magnitude below 2²² to an integer, which then sits
/// in the low mantissa bits.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `exp(x)` for `x` in [−87, 88] (the caller keeps it there), branch-free so that loops over
/// slices vectorize (SSE2 is enough): `2ⁿ · p(r)` with `n = round(x / ln 2)`, `r = x − n ln 2`
/// split in two parts, and a degree-6 Taylor polynomial for `p` (relative error below 2e-7 on
/// |r| ≤ ln 2 / 2).
#[inline(always)]
fn fast_exp(x: f32) -> f32 {
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let shifted = x * LOG2_E + ROUND_MAGIC;
    let n = shifted - ROUND_MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // The integer n sits in the low bits of `shifted` with offset 0x40_0000 (from 1.5 · 2²³).
    let n_bits = shifted.to_bits().wrapping_sub(0x4B40_0000);
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    p * scale
}

/// A fast, vectorizable `tanh` for `f32`: `1 − 2 / (e^{2x} + 1)` with a branch-free `exp`
/// (Cody–Waite reduction and a degree-6 polynomial), `x` clamped to ±9 first. Absolute error
/// below 1e-6 everywhere (tested against `f32::tanh`); near 0 the error is absolute (about
/// 1e-7), not relative; within 1e-7 of ±1 beyond |x| = 9; NaN stays NaN. About 5× faster than
/// libm's `tanhf` on SSE2, 10× with AVX.
#[inline(always)]
pub fn fast_tanh(x: f32) -> f32 {
    let e = fast_exp(2.0 * x.clamp(-9.0, 9.0));
    1.0 - 2.0 / (e + 1.0)
}

/// A row-major or transposed view of a flat slice: element (i, j) at `i·row_stride +
/// j·col_stride`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Strides {
    pub rows: usize,
    pub cols: usize,
    pub row_stride: usize,
    pub col_stride: usize,
}

impl Strides {
    /// A row-major `rows × cols` matrix.
    pub fn row_major(rows: usize, cols: usize) -> Strides {
        Strides {
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }
    /// The transpose of this view (no data moves).
    pub fn t(self) -> Strides {
        Strides {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
        }
    }
}

/// The largest dimension nalgebra keeps to its own (small-matrix) loops.
const SMALL_DIM: usize = 5;

/// `c = alpha · a · b + beta · c` on strided views of flat slices.
///
/// Panics if a slice is too short for its view or the shapes do not chain (internal misuse).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm<T: Real>(
    alpha: T,
    a: &[T],
    sa: Strides,
    b: &[T],
    sb: Strides,
    beta: T,
    c: &mut [T],
    sc: Strides,
) {
    debug_assert_eq!(sa.cols, sb.rows);
    debug_assert_eq!((sa.rows, sb.cols), (sc.rows, sc.cols));
    if sa.rows == 0 || sb.cols == 0 {
        return;
    }
    // nalgebra hands only products with every dimension above 5 to matrixmultiply; its own
    // fallback mishandles strided views, so small products take this loop.
    if sa.rows <= SMALL_DIM || sa.cols <= SMALL_DIM || sb.cols <= SMALL_DIM {
        for i in 0..sc.rows {
            for j in 0..sc.cols {
                let mut acc = T::zero();
                for k in 0..sa.cols {
                    acc += a[i * sa.row_stride + k * sa.col_stride]
                        * b[k * sb.row_stride + j * sb.col_stride];
                }
                let c_ij = &mut c[i * sc.row_stride + j * sc.col_stride];
                *c_ij = if beta == T::zero() {
                    alpha * acc
                } else {
                    alpha * acc + beta * *c_ij
                };
            }
        }
        return;
    }
    let av = MatrixView::<T, Dyn, Dyn, Dyn, Dyn>::from_slice_with_strides_generic(
        a,
        Dyn(sa.rows),
        Dyn(sa.cols),
        Dyn(sa.row_stride),
        Dyn(sa.col_stride),
    );
    let bv = MatrixView::<T, Dyn, Dyn, Dyn, Dyn>::from_slice_with_strides_generic(
        b,
        Dyn(sb.rows),
        Dyn(sb.cols),
        Dyn(sb.row_stride),
        Dyn(sb.col_stride),
    );
    let mut cv = MatrixViewMut::<T, Dyn, Dyn, Dyn, Dyn>::from_slice_with_strides_generic(
        c,
        Dyn(sc.rows),
        Dyn(sc.cols),
        Dyn(sc.row_stride),
        Dyn(sc.col_stride),
    );
    cv.gemm(alpha, &av, &bv, beta);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_is_within_1e_6_of_libm() {
        let mut worst = 0.0f32;
        let mut x = -12.0f32;
        while x < 12.0 {
            worst = worst.max((fast_tanh(x) - x.tanh()).abs());
            x += 1.3e-4;
        }
        for x in [
            0.0f32, 1e-30, -1e-8, 0.124_999, 0.125, 0.125_001, 9.0, -9.0, 50.0, -1e30,
        ] {
            worst = worst.max((fast_tanh(x) - x.tanh()).abs());
        }
        assert!(worst < 1e-6, "worst error {worst}");
        assert!(fast_tanh(f32::NAN).is_nan());
        assert!((fast_tanh(f32::INFINITY) - 1.0).abs() < 1e-6);
        assert!((fast_tanh(f32::NEG_INFINITY) + 1.0).abs() < 1e-6);
    }

    #[test]
    fn gemm_on_transposed_views_matches_a_loop() {
        // a: 7 × 9 row-major; b stored as 8 × 9 row-major and used transposed (9 × 8).
        let a: Vec<f64> = (0..63).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..72).map(|i| (i as f64 * 0.11).cos()).collect();
        let mut c = vec![1.0; 56];
        let (sa, sb, sc) = (
            Strides::row_major(7, 9),
            Strides::row_major(8, 9).t(),
            Strides::row_major(7, 8),
        );
        gemm(2.0, &a, sa, &b, sb, 0.5, &mut c, sc);
        for i in 0..7 {
            for j in 0..8 {
                let dot: f64 = (0..9).map(|k| a[i * 9 + k] * b[j * 9 + k]).sum();
                assert!((c[i * 8 + j] - (2.0 * dot + 0.5)).abs() < 1e-12);
            }
        }
    }
}
