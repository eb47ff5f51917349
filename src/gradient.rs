//! Image gradients and orientation binning: for every pixel, its gradient by centred differences and
//! the vote it casts into the orientation histogram.
//!
//! A pixel with gradient (gx, gy) has magnitude m = sqrt(gx² + gy²) and orientation
//! a = atan2(gy, gx) (image coordinates, y down), folded into [0, π) for unsigned bins or [0, 2π) for
//! signed ones. Bin i is centred on (i + 0.5) · w with w = range / bins, and the vote is split
//! linearly between the two nearest bin centres (Dalal & Triggs 2005):
//!
//! ```text
//!   p = a / w - 0.5      b0 = floor(p) mod bins      b1 = (b0 + 1) mod bins
//!   vote(b0) = m (1 - frac(p))                       vote(b1) = m frac(p)
//! ```
//!
//! Votes are fixed point, in units of 1 / [`VOTE_SCALE`] gray level, so that the integral histograms
//! built from them are exact integers (see `hog.rs`). The orientation uses [`atan2_approx`] (max error
//! 1e-5 rad); the scalar, `simd128`, SSE2 and AVX2 kernels compute bit-identical votes.

use crate::error::{Error, Result};
use crate::image::GrayImage;

/// Fixed-point scale of a vote: a gradient magnitude of 1 gray level is 1024 units. At most
/// 255·√2·1024 ≈ 369,000 units per pixel, so any rectangle up to [`MAX_RECT_AREA_PX`] sums below
/// 2^32 and wrapping-`u32` integral histograms give exact rectangle sums.
pub const VOTE_SCALE: f32 = 1024.0;

/// The largest rectangle (in pixels) whose histogram can be read exactly: floor(2^32 / 369,300).
pub const MAX_RECT_AREA_PX: usize = 11_600;

/// The most orientation bins supported.
pub const MAX_BINS: usize = 32;

/// Options for [`Binning::from_options`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BinningOptions {
    /// Number of orientation bins, 2..=32. 9 by default (Dalal & Triggs).
    pub bins: usize,
    /// `true`: orientations over [0, 2π) (the gradient's sign counts); `false`: over [0, π).
    pub signed: bool,
}

impl Default for BinningOptions {
    fn default() -> Self {
        Self { bins: 9, signed: false }
    }
}

/// Validated orientation binning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Binning {
    bins: usize,
    signed: bool,
    inv_bin_width: f32,
}

impl Binning {
    /// Validates `options`.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for `bins` outside 2..=32.
    pub fn from_options(options: &BinningOptions) -> Result<Self> {
        if !(2..=MAX_BINS).contains(&options.bins) {
            return Err(Error::InvalidOption {
                name: "bins",
                value: options.bins.to_string(),
                expected: "2..=32 orientation bins",
            });
        }
        let range = if options.signed { std::f32::consts::TAU } else { std::f32::consts::PI };
        Ok(Self { bins: options.bins, signed: options.signed, inv_bin_width: options.bins as f32 / range })
    }

    /// Number of bins.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Whether orientations span [0, 2π) rather than [0, π).
    pub fn signed(&self) -> bool {
        self.signed
    }

    /// The bins rounded up to a multiple of 4: the per-pixel stride of histogram storage, so a pixel's
    /// bins fill whole 128-bit SIMD lanes.
    pub fn stride(&self) -> usize {
        self.bins.div_ceil(4) * 4
    }

    /// The gradient orientation at the centre of bin `i`, in radians (image coordinates, y down).
    pub fn center_rad(&self, i: usize) -> f32 {
        (i as f32 + 0.5) / self.inv_bin_width
    }

    /// The vote of one pixel with gradient (`gx`, `gy`) in gray levels.
    pub fn vote(&self, gx: f32, gy: f32) -> Vote {
        self.votes_lanes(&[gx], &[gy])[0]
    }
}

impl Binning {
    /// The votes of `N` pixels, written lane-wise (each step a loop over the lanes, selects instead of
    /// branches) so that the compiler vectorises it for `N` > 1; [`Binning::vote`] is the `N` = 1 case.
    ///
    /// a >= 0, so p >= -0.5 and floor(p) is -1 for negative p and trunc(p) otherwise; likewise the
    /// roundings are of non-negative values, where truncation is floor. Written with truncating casts
    /// (no libm floor) so that it vectorises natively; the simd128 kernel uses f32x4_floor and gets
    /// the same values.
    #[inline(always)]
    fn votes_lanes<const N: usize>(&self, gx: &[f32; N], gy: &[f32; N]) -> [Vote; N] {
        let range = if self.signed { std::f32::consts::TAU } else { std::f32::consts::PI };
        let mut out = [Vote::default(); N];
        for i in 0..N {
            let (x, y) = (gx[i], gy[i]);
            let m = (x * x + y * y).sqrt();
            let r = atan2_approx(y, x);
            let a = if r < 0.0 { r + range } else { r };
            let p = a * self.inv_bin_width - 0.5;
            let fl = if p < 0.0 { -1 } else { p as i32 };
            let frac = p - fl as f32;
            let b0 = if fl < 0 { fl + self.bins as i32 } else { fl };
            let total = (m * VOTE_SCALE + 0.5) as u32;
            let w1 = (frac * total as f32 + 0.5) as u32;
            out[i] = Vote { bin: b0 as u32, w0: total - w1, w1 };
        }
        out
    }
}

/// One pixel's vote: `w0` units to bin `bin`, `w1` units to bin `(bin + 1) mod bins`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Vote {
    /// The lower of the two bins voted for.
    pub bin: u32,
    /// Units (1 / [`VOTE_SCALE`] gray level) for `bin`.
    pub w0: u32,
    /// Units for the next bin, cyclically.
    pub w1: u32,
}

/// atan2(y, x) in (-π, π], with a max error of about 1e-5 rad; 0 for (0, 0). A degree-11 odd
/// polynomial for atan on [0, 1] and octant reflections, written so that the `simd128` kernel can
/// do exactly the same float operations in the same order (reflections as selects, so that loops
/// calling it vectorise).
#[inline(always)]
pub fn atan2_approx(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    let num = ax.min(ay);
    let den = ax.max(ay).max(f32::MIN_POSITIVE);
    let t = num / den;
    let s = t * t;
    let mut r = ATAN_C[5];
    r = r * s + ATAN_C[4];
    r = r * s + ATAN_C[3];
    r = r * s + ATAN_C[2];
    r = r * s + ATAN_C[1];
    r = r * s + ATAN_C[0];
    r *= t;
    r = if ay > ax { std::f32::consts::FRAC_PI_2 - r } else { r };
    r = if x < 0.0 { std::f32::consts::PI - r } else { r };
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// Coefficients of atan(t) ≈ t · Σ c_k t^(2k) on [0, 1] (minimax, max error 1e-5 rad).
const ATAN_C: [f32; 6] = [0.999_977_26, -0.332_623_47, 0.193_543_46, -0.116_432_87, 0.052_653_32, -0.011_721_2];

/// The centred-difference gradient of `img` at (x, y), replicating edge pixels (so the outermost
/// pixels get one-sided differences). Plain and slow: the reference the row kernels are tested
/// against, and a convenience for single pixels.
pub fn gradient_at(img: &GrayImage, x: usize, y: usize) -> (i32, i32) {
    let (w, h) = (img.width(), img.height());
    let xl = x.saturating_sub(1);
    let xr = (x + 1).min(w - 1);
    let yu = y.saturating_sub(1);
    let yd = (y + 1).min(h - 1);
    let gx = i32::from(img.get(xr, y)) - i32::from(img.get(xl, y));
    let gy = i32::from(img.get(x, yd)) - i32::from(img.get(x, yu));
    (gx, gy)
}

/// The votes of every pixel of row `y` of `img`, written to `out` (length `img.width()`). Uses the
/// `simd128` kernel when the crate is built with that target feature, on x86_64 the AVX2 kernel
/// where the CPU has it (checked at run time) and the SSE2 one otherwise, and the scalar one
/// elsewhere; all give identical results.
///
/// # Errors
/// [`Error::OutputLength`] if `out.len() != img.width()`.
pub fn row_votes(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote]) -> Result<()> {
    check_row(img, out)?;
    #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
    simd::row_votes(img, y, binning, out);
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU was just found to have AVX2.
        unsafe { avx2::row_votes(img, y, binning, out) };
    } else {
        // SAFETY: SSE2 is part of the x86_64 baseline, so every x86_64 CPU has it.
        unsafe { sse2::row_votes(img, y, binning, out) };
    }
    #[cfg(not(any(all(target_arch = "wasm32", target_feature = "simd128"), target_arch = "x86_64")))]
    row_votes_scalar_unchecked(img, y, binning, out);
    Ok(())
}

/// The scalar kernel of [`row_votes`], available in every build so that tests can compare it with
/// the SIMD one.
///
/// # Errors
/// [`Error::OutputLength`] if `out.len() != img.width()`.
pub fn row_votes_scalar(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote]) -> Result<()> {
    check_row(img, out)?;
    row_votes_scalar_unchecked(img, y, binning, out);
    Ok(())
}

fn check_row(img: &GrayImage, out: &[Vote]) -> Result<()> {
    if out.len() != img.width() {
        return Err(Error::OutputLength { what: "row votes", expected: img.width(), actual: out.len() });
    }
    Ok(())
}

fn row_votes_scalar_unchecked(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote]) {
    let w = img.width();
    let h = img.height();
    let row = img.row(y);
    let up = img.row(y.saturating_sub(1));
    let down = img.row((y + 1).min(h - 1));
    let edge = |x: usize| {
        let gx = f32::from(row[(x + 1).min(w - 1)]) - f32::from(row[x.saturating_sub(1)]);
        binning.vote(gx, f32::from(down[x]) - f32::from(up[x]))
    };
    // Interior pixels in groups of LANES with every step a loop over fixed-size arrays, which the
    // compiler vectorises (native SSE2 here runs about 2x faster than pixel by pixel); the
    // arithmetic is `Binning::vote`'s, so the results are the same.
    const LANES: usize = 8;
    let mut x = 1;
    while x + LANES < w {
        let mut gx = [0.0f32; LANES];
        let mut gy = [0.0f32; LANES];
        for i in 0..LANES {
            gx[i] = f32::from(row[x + i + 1]) - f32::from(row[x + i - 1]);
            gy[i] = f32::from(down[x + i]) - f32::from(up[x + i]);
        }
        let votes = binning.votes_lanes(&gx, &gy);
        out[x..x + LANES].copy_from_slice(&votes);
        x += LANES;
    }
    out[0] = edge(0);
    for (xi, o) in out.iter_mut().enumerate().skip(x.max(1)) {
        *o = edge(xi);
    }
}

/// The votes of pixel 0 and of pixels `from..` of row `y` by the scalar code: what the SIMD kernels
/// leave (the left edge, and the tail of fewer than a vector of pixels with the right edge).
#[cfg(any(target_arch = "x86_64", all(target_arch = "wasm32", target_feature = "simd128")))]
fn edges_and_tail(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote], from: usize) {
    let (w, h) = (img.width(), img.height());
    let row = img.row(y);
    let up = img.row(y.saturating_sub(1));
    let down = img.row((y + 1).min(h - 1));
    let mut scalar = |x: usize| {
        let gx = f32::from(row[(x + 1).min(w - 1)]) - f32::from(row[x.saturating_sub(1)]);
        let gy = f32::from(down[x]) - f32::from(up[x]);
        out[x] = binning.vote(gx, gy);
    };
    scalar(0);
    for x in from.max(1)..w {
        scalar(x);
    }
}

#[cfg(target_arch = "x86_64")]
mod sse2 {
    //! The SSE2 twin of the scalar kernel (SSE2 is part of every x86_64): the same float operations
    //! lane-wise, so the votes are bit-identical. The compiler does not vectorise the scalar
    //! kernel's float-to-int casts (Rust's `as` saturates, SSE2's `cvttps2dq` does not), which left
    //! native builds slower than the browser's simd128 one; here every value is in range of
    //! `cvttps2dq` by construction (at most 255·√2·1024 units).
    #![allow(unsafe_code)]
    use super::{Binning, Vote, ATAN_C, VOTE_SCALE};
    use crate::image::GrayImage;
    use core::arch::x86_64::*;

    /// Loads 4 consecutive bytes of `src` starting at `i` as four f32 lanes.
    #[inline]
    #[target_feature(enable = "sse2")]
    fn load4(src: &[u8], i: usize) -> __m128 {
        let b = &src[i..i + 4];
        let packed = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let zero = _mm_setzero_si128();
        let v = _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(packed), zero), zero);
        _mm_cvtepi32_ps(v)
    }

    /// `mask ? a : b` lane-wise.
    #[inline]
    #[target_feature(enable = "sse2")]
    fn select(mask: __m128, a: __m128, b: __m128) -> __m128 {
        _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b))
    }

    #[inline]
    #[target_feature(enable = "sse2")]
    fn atan2(y: __m128, x: __m128) -> __m128 {
        let sign = _mm_set1_ps(-0.0);
        let ax = _mm_andnot_ps(sign, x);
        let ay = _mm_andnot_ps(sign, y);
        let num = _mm_min_ps(ax, ay);
        let den = _mm_max_ps(_mm_max_ps(ax, ay), _mm_set1_ps(f32::MIN_POSITIVE));
        let t = _mm_div_ps(num, den);
        let s = _mm_mul_ps(t, t);
        let mut r = _mm_set1_ps(ATAN_C[5]);
        for c in [ATAN_C[4], ATAN_C[3], ATAN_C[2], ATAN_C[1], ATAN_C[0]] {
            r = _mm_add_ps(_mm_mul_ps(r, s), _mm_set1_ps(c));
        }
        r = _mm_mul_ps(r, t);
        let zero = _mm_setzero_ps();
        r = select(_mm_cmpgt_ps(ay, ax), _mm_sub_ps(_mm_set1_ps(core::f32::consts::FRAC_PI_2), r), r);
        r = select(_mm_cmplt_ps(x, zero), _mm_sub_ps(_mm_set1_ps(core::f32::consts::PI), r), r);
        select(_mm_cmplt_ps(y, zero), _mm_xor_ps(r, sign), r)
    }

    #[target_feature(enable = "sse2")]
    pub(super) fn row_votes(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote]) {
        let w = img.width();
        let h = img.height();
        let row = img.row(y);
        let up = img.row(y.saturating_sub(1));
        let down = img.row((y + 1).min(h - 1));
        let range = if binning.signed { core::f32::consts::TAU } else { core::f32::consts::PI };
        let range_v = _mm_set1_ps(range);
        let inv_w = _mm_set1_ps(binning.inv_bin_width);
        let bins_v = _mm_set1_epi32(binning.bins as i32);
        let half = _mm_set1_ps(0.5);
        let zero = _mm_setzero_ps();
        let scale = _mm_set1_ps(VOTE_SCALE);
        let (mut b0s, mut w0s, mut w1s) = ([0u32; 4], [0u32; 4], [0u32; 4]);
        // Interior pixels 1..w-1 four at a time; the edges and the tail go through the scalar code.
        let mut x = 1;
        while x + 4 < w {
            let gx = _mm_sub_ps(load4(row, x + 1), load4(row, x - 1));
            let gy = _mm_sub_ps(load4(down, x), load4(up, x));
            let m = _mm_sqrt_ps(_mm_add_ps(_mm_mul_ps(gx, gx), _mm_mul_ps(gy, gy)));
            let mut a = atan2(gy, gx);
            a = select(_mm_cmplt_ps(a, zero), _mm_add_ps(a, range_v), a);
            let p = _mm_sub_ps(_mm_mul_ps(a, inv_w), half);
            // p >= -0.5: floor(p) is -1 below 0 and the truncation above.
            let negative = _mm_castps_si128(_mm_cmplt_ps(p, zero));
            let fl = _mm_or_si128(_mm_andnot_si128(negative, _mm_cvttps_epi32(p)), negative);
            let frac = _mm_sub_ps(p, _mm_cvtepi32_ps(fl));
            let b0 = _mm_add_epi32(fl, _mm_and_si128(negative, bins_v));
            let total = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(m, scale), half));
            let w1 = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(frac, _mm_cvtepi32_ps(total)), half));
            let w0 = _mm_sub_epi32(total, w1);
            // SAFETY: each store writes 16 bytes into a [u32; 4]; unaligned stores need no alignment.
            unsafe {
                _mm_storeu_si128(b0s.as_mut_ptr().cast(), b0);
                _mm_storeu_si128(w0s.as_mut_ptr().cast(), w0);
                _mm_storeu_si128(w1s.as_mut_ptr().cast(), w1);
            }
            for (k, o) in out[x..x + 4].iter_mut().enumerate() {
                *o = Vote { bin: b0s[k], w0: w0s[k], w1: w1s[k] };
            }
            x += 4;
        }
        super::edges_and_tail(img, y, binning, out, x);
    }
}

/// The SSE2 kernel even where AVX2 is there, for tests to compare with the scalar one.
#[cfg(all(test, target_arch = "x86_64"))]
fn row_votes_sse2(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote]) -> Result<()> {
    check_row(img, out)?;
    // SAFETY: SSE2 is part of the x86_64 baseline.
    #[allow(unsafe_code)]
    unsafe {
        sse2::row_votes(img, y, binning, out)
    };
    Ok(())
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! The AVX2 twin of the SSE2 kernel, eight pixels at a time, chosen at run time where the CPU
    //! has AVX2: the same float operations lane-wise (no FMA: multiplies and adds stay separate,
    //! each rounded), so the votes are bit-identical to the scalar kernel's.
    #![allow(unsafe_code)]
    use super::{Binning, Vote, ATAN_C, VOTE_SCALE};
    use crate::image::GrayImage;
    use core::arch::x86_64::*;

    /// Loads 8 consecutive bytes of `src` starting at `i` as eight f32 lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn load8(src: &[u8], i: usize) -> __m256 {
        let b: [u8; 8] = src[i..i + 8].try_into().unwrap_or([0; 8]);
        let packed = _mm_cvtsi64_si128(i64::from_le_bytes(b));
        _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(packed))
    }

    /// `mask ? a : b` lane-wise.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn select(mask: __m256, a: __m256, b: __m256) -> __m256 {
        _mm256_or_ps(_mm256_and_ps(mask, a), _mm256_andnot_ps(mask, b))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn atan2(y: __m256, x: __m256) -> __m256 {
        let sign = _mm256_set1_ps(-0.0);
        let ax = _mm256_andnot_ps(sign, x);
        let ay = _mm256_andnot_ps(sign, y);
        let num = _mm256_min_ps(ax, ay);
        let den = _mm256_max_ps(_mm256_max_ps(ax, ay), _mm256_set1_ps(f32::MIN_POSITIVE));
        let t = _mm256_div_ps(num, den);
        let s = _mm256_mul_ps(t, t);
        let mut r = _mm256_set1_ps(ATAN_C[5]);
        for c in [ATAN_C[4], ATAN_C[3], ATAN_C[2], ATAN_C[1], ATAN_C[0]] {
            r = _mm256_add_ps(_mm256_mul_ps(r, s), _mm256_set1_ps(c));
        }
        r = _mm256_mul_ps(r, t);
        let zero = _mm256_setzero_ps();
        let pi_2 = _mm256_set1_ps(core::f32::consts::FRAC_PI_2);
        r = select(_mm256_cmp_ps::<_CMP_GT_OQ>(ay, ax), _mm256_sub_ps(pi_2, r), r);
        r = select(_mm256_cmp_ps::<_CMP_LT_OQ>(x, zero), _mm256_sub_ps(_mm256_set1_ps(core::f32::consts::PI), r), r);
        select(_mm256_cmp_ps::<_CMP_LT_OQ>(y, zero), _mm256_xor_ps(r, sign), r)
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn row_votes(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote]) {
        let w = img.width();
        let h = img.height();
        let row = img.row(y);
        let up = img.row(y.saturating_sub(1));
        let down = img.row((y + 1).min(h - 1));
        let range = if binning.signed { core::f32::consts::TAU } else { core::f32::consts::PI };
        let range_v = _mm256_set1_ps(range);
        let inv_w = _mm256_set1_ps(binning.inv_bin_width);
        let bins_v = _mm256_set1_epi32(binning.bins as i32);
        let half = _mm256_set1_ps(0.5);
        let zero = _mm256_setzero_ps();
        let scale = _mm256_set1_ps(VOTE_SCALE);
        let (mut b0s, mut w0s, mut w1s) = ([0u32; 8], [0u32; 8], [0u32; 8]);
        // Interior pixels 1..w-1 eight at a time; the edges and the tail go through the scalar code.
        let mut x = 1;
        while x + 8 < w {
            let gx = _mm256_sub_ps(load8(row, x + 1), load8(row, x - 1));
            let gy = _mm256_sub_ps(load8(down, x), load8(up, x));
            let m = _mm256_sqrt_ps(_mm256_add_ps(_mm256_mul_ps(gx, gx), _mm256_mul_ps(gy, gy)));
            let mut a = atan2(gy, gx);
            a = select(_mm256_cmp_ps::<_CMP_LT_OQ>(a, zero), _mm256_add_ps(a, range_v), a);
            let p = _mm256_sub_ps(_mm256_mul_ps(a, inv_w), half);
            // p >= -0.5: floor(p) is -1 below 0 and the truncation above.
            let negative = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(p, zero));
            let fl = _mm256_or_si256(_mm256_andnot_si256(negative, _mm256_cvttps_epi32(p)), negative);
            let frac = _mm256_sub_ps(p, _mm256_cvtepi32_ps(fl));
            let b0 = _mm256_add_epi32(fl, _mm256_and_si256(negative, bins_v));
            let total = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(m, scale), half));
            let w1 = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(frac, _mm256_cvtepi32_ps(total)), half));
            let w0 = _mm256_sub_epi32(total, w1);
            // SAFETY: each store writes 32 bytes into a [u32; 8]; unaligned stores need no alignment.
            unsafe {
                _mm256_storeu_si256(b0s.as_mut_ptr().cast(), b0);
                _mm256_storeu_si256(w0s.as_mut_ptr().cast(), w0);
                _mm256_storeu_si256(w1s.as_mut_ptr().cast(), w1);
            }
            for (k, o) in out[x..x + 8].iter_mut().enumerate() {
                *o = Vote { bin: b0s[k], w0: w0s[k], w1: w1s[k] };
            }
            x += 8;
        }
        super::edges_and_tail(img, y, binning, out, x);
    }
}

#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
mod simd {
    //! The `simd128` twin of the scalar kernel: the same float operations lane-wise, so the votes are
    //! bit-identical.
    use super::{Binning, Vote, ATAN_C, VOTE_SCALE};
    use crate::image::GrayImage;
    use core::arch::wasm32::*;

    /// Loads 4 consecutive bytes of `src` starting at `i` as four f32 lanes.
    #[inline(always)]
    fn load4(src: &[u8], i: usize) -> v128 {
        let b = &src[i..i + 4];
        let packed = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let bytes = u32x4_splat(packed);
        // Spread byte k of lane 0 into lane k, then widen to 32 bits.
        let spread = u8x16_swizzle(bytes, i8x16(0, -1, -1, -1, 1, -1, -1, -1, 2, -1, -1, -1, 3, -1, -1, -1));
        f32x4_convert_i32x4(spread)
    }

    #[inline(always)]
    fn atan2(y: v128, x: v128) -> v128 {
        let ax = f32x4_abs(x);
        let ay = f32x4_abs(y);
        let num = f32x4_pmin(ay, ax);
        let den = f32x4_max(f32x4_pmax(ay, ax), f32x4_splat(f32::MIN_POSITIVE));
        let t = f32x4_div(num, den);
        let s = f32x4_mul(t, t);
        let mut r = f32x4_splat(ATAN_C[5]);
        for c in [ATAN_C[4], ATAN_C[3], ATAN_C[2], ATAN_C[1], ATAN_C[0]] {
            r = f32x4_add(f32x4_mul(r, s), f32x4_splat(c));
        }
        r = f32x4_mul(r, t);
        r = v128_bitselect(f32x4_sub(f32x4_splat(core::f32::consts::FRAC_PI_2), r), r, f32x4_gt(ay, ax));
        r = v128_bitselect(f32x4_sub(f32x4_splat(core::f32::consts::PI), r), r, f32x4_lt(x, f32x4_splat(0.0)));
        v128_bitselect(f32x4_neg(r), r, f32x4_lt(y, f32x4_splat(0.0)))
    }

    pub(super) fn row_votes(img: &GrayImage, y: usize, binning: &Binning, out: &mut [Vote]) {
        let w = img.width();
        let h = img.height();
        let row = img.row(y);
        let up = img.row(y.saturating_sub(1));
        let down = img.row((y + 1).min(h - 1));
        let range = if binning.signed { core::f32::consts::TAU } else { core::f32::consts::PI };
        let range_v = f32x4_splat(range);
        let inv_w = f32x4_splat(binning.inv_bin_width);
        let bins_v = f32x4_splat(binning.bins as f32);
        let half = f32x4_splat(0.5);
        let zero = f32x4_splat(0.0);
        let scale = f32x4_splat(VOTE_SCALE);
        // Interior pixels 1..w-1 four at a time; the edges and the tail go through the scalar code.
        let mut x = 1;
        while x + 4 < w {
            let gx = f32x4_sub(load4(row, x + 1), load4(row, x - 1));
            let gy = f32x4_sub(load4(down, x), load4(up, x));
            let m = f32x4_sqrt(f32x4_add(f32x4_mul(gx, gx), f32x4_mul(gy, gy)));
            let mut a = atan2(gy, gx);
            a = v128_bitselect(f32x4_add(a, range_v), a, f32x4_lt(a, zero));
            let p = f32x4_sub(f32x4_mul(a, inv_w), half);
            let fl = f32x4_floor(p);
            let frac = f32x4_sub(p, fl);
            let b0 = v128_bitselect(f32x4_add(fl, bins_v), fl, f32x4_lt(fl, zero));
            let total = f32x4_floor(f32x4_add(f32x4_mul(m, scale), half));
            let w1 = f32x4_floor(f32x4_add(f32x4_mul(frac, total), half));
            let w0 = f32x4_sub(total, w1);
            let b0 = u32x4_trunc_sat_f32x4(b0);
            let w0 = u32x4_trunc_sat_f32x4(w0);
            let w1 = u32x4_trunc_sat_f32x4(w1);
            let o = &mut out[x..x + 4];
            o[0] = Vote {
                bin: u32x4_extract_lane::<0>(b0),
                w0: u32x4_extract_lane::<0>(w0),
                w1: u32x4_extract_lane::<0>(w1),
            };
            o[1] = Vote {
                bin: u32x4_extract_lane::<1>(b0),
                w0: u32x4_extract_lane::<1>(w0),
                w1: u32x4_extract_lane::<1>(w1),
            };
            o[2] = Vote {
                bin: u32x4_extract_lane::<2>(b0),
                w0: u32x4_extract_lane::<2>(w0),
                w1: u32x4_extract_lane::<2>(w1),
            };
            o[3] = Vote {
                bin: u32x4_extract_lane::<3>(b0),
                w0: u32x4_extract_lane::<3>(w0),
                w1: u32x4_extract_lane::<3>(w1),
            };
            x += 4;
        }
        super::edges_and_tail(img, y, binning, out, x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    fn unsigned9() -> Binning {
        Binning::from_options(&BinningOptions::default()).unwrap()
    }

    #[test]
    fn rejects_bad_bin_counts() {
        for bins in [0, 1, 33, 1000] {
            let err = Binning::from_options(&BinningOptions { bins, signed: false }).unwrap_err();
            assert!(matches!(err, Error::InvalidOption { name: "bins", .. }));
        }
        assert_eq!(Binning::from_options(&BinningOptions { bins: 9, signed: true }).unwrap().stride(), 12);
        assert_eq!(Binning::from_options(&BinningOptions { bins: 8, signed: true }).unwrap().stride(), 8);
    }

    #[test]
    fn atan2_approx_is_within_its_bound_everywhere() {
        let mut worst = 0.0f64;
        for gy in -255..=255 {
            for gx in (-255..=255).step_by(3) {
                if gx == 0 && gy == 0 {
                    continue;
                }
                let exact = f64::from(gy).atan2(f64::from(gx));
                let approx = f64::from(atan2_approx(gy as f32, gx as f32));
                let mut d = (exact - approx).abs();
                // -π and π are the same direction.
                d = d.min((d - std::f64::consts::TAU).abs());
                worst = worst.max(d);
            }
        }
        assert!(worst < 1.2e-5, "worst atan2 error {worst}");
        assert_eq!(atan2_approx(0.0, 0.0), 0.0);
    }

    /// The units a vote puts in each bin.
    fn mass(b: &Binning, v: Vote) -> Vec<u32> {
        let mut m = vec![0; b.bins()];
        m[v.bin as usize] += v.w0;
        m[(v.bin as usize + 1) % b.bins()] += v.w1;
        m
    }

    #[test]
    fn known_gradients_vote_into_known_bins() {
        let b = unsigned9(); // 20° bins centred on 10°, 30°, ..., 170°
                             // A horizontal gradient (a vertical edge) of 10 gray levels: angle 0, halfway between the
                             // centres of bins 8 (170°) and 0 (10°).
        let v = b.vote(10.0, 0.0);
        assert_eq!(v.bin, 8);
        assert_eq!(v.w0 + v.w1, 10 * 1024);
        assert!((i64::from(v.w0) - i64::from(v.w1)).abs() <= 1);
        // 10° exactly: (almost) everything into bin 0, whichever side of the centre the
        // approximation lands.
        let a = 10f32.to_radians();
        let m = mass(&b, b.vote(a.cos() * 100.0, a.sin() * 100.0));
        assert!(m[0] > 102_390 && m.iter().sum::<u32>() == 102_400, "{m:?}");
        // 90° (a vertical gradient) is the centre of bin 4; -90° folds onto it for unsigned bins.
        for gy in [4.0, -4.0] {
            let m = mass(&b, b.vote(0.0, gy));
            assert!(m[4] >= 4090 && m.iter().sum::<u32>() == 4096, "{m:?}");
        }
        // 45°: 3/4 of the way from bin 1 (30°) to bin 2 (50°).
        let m = mass(&b, b.vote(3.0, 3.0));
        let total = (18f32.sqrt() * 1024.0 + 0.5).floor() as u32;
        assert_eq!(m.iter().sum::<u32>(), total);
        assert!((f64::from(m[2]) / f64::from(total) - 0.75).abs() < 1e-3, "{m:?}");
        // Signed: -90° stays at 270°, a quarter of the way from bin 6 (260°) to bin 7 (300°) of 9
        // signed bins (40° wide, centred on 20°, 60°, ...); +90° lies between bins 1 and 2.
        let s = Binning::from_options(&BinningOptions { bins: 9, signed: true }).unwrap();
        let m = mass(&s, s.vote(0.0, -4.0));
        assert!(m[6].abs_diff(3072) <= 2 && m[7].abs_diff(1024) <= 2, "{m:?}");
        let up = mass(&s, s.vote(0.0, 4.0)); // 90°: three quarters of the way from 60° to 100°
        assert!(up[2].abs_diff(3072) <= 2 && up[1].abs_diff(1024) <= 2, "{up:?}");
        // A zero gradient votes nothing.
        assert!(mass(&b, b.vote(0.0, 0.0)).iter().all(|&u| u == 0));
    }

    #[test]
    fn gradient_uses_centred_differences_with_replicated_edges() {
        let img = GrayImage::from_vec(3, 3, vec![0, 10, 30, 5, 15, 35, 10, 20, 40]).unwrap();
        assert_eq!(gradient_at(&img, 1, 1), (30, 10));
        assert_eq!(gradient_at(&img, 0, 0), (10, 5));
        assert_eq!(gradient_at(&img, 2, 2), (20, 5));
    }

    #[test]
    fn row_kernel_matches_the_per_pixel_definition() {
        let w = 23; // not a multiple of 4: exercises the SIMD tail
        let data: Vec<u8> = (0..w * 7).map(|i| ((i * 97 + 13) % 251) as u8).collect();
        let img = GrayImage::from_vec(w, 7, data).unwrap();
        for binning in [unsigned9(), Binning::from_options(&BinningOptions { bins: 18, signed: true }).unwrap()] {
            let mut fast = vec![Vote::default(); w];
            let mut scalar = vec![Vote::default(); w];
            for y in 0..7 {
                row_votes(&img, y, &binning, &mut fast).unwrap();
                row_votes_scalar(&img, y, &binning, &mut scalar).unwrap();
                assert_eq!(fast, scalar, "row {y}: the dispatched kernel differs from the scalar one");
                for (x, v) in scalar.iter().enumerate() {
                    let (gx, gy) = gradient_at(&img, x, y);
                    assert_eq!(*v, binning.vote(gx as f32, gy as f32));
                }
            }
        }
        let mut short = vec![Vote::default(); w - 1];
        assert!(matches!(row_votes(&img, 0, &unsigned9(), &mut short), Err(Error::OutputLength { .. })));
    }
    #[test]
    fn the_dispatched_kernel_matches_the_scalar_one_for_every_gradient() {
        // Row 1 of a 3-row image: gx = mid[x+1] - mid[x-1], gy = down[x] - up[x]. Every (gx, gy)
        // in [-255, 255]² once, 4 pixels at a time plus the edges, over many images.
        let w = 1024;
        let (mut fast, mut scalar) = (vec![Vote::default(); w], vec![Vote::default(); w]);
        let binnings = [unsigned9(), Binning::from_options(&BinningOptions { bins: 12, signed: true }).unwrap()];
        let mut pairs = (-255i32..=255).flat_map(|gx| (-255i32..=255).map(move |gy| (gx, gy)));
        let mut done = false;
        while !done {
            let mut px = vec![0u8; 3 * w];
            // Pixels 2, 6, 10, ... get a chosen gradient: their left/right neighbours and the
            // pixels above and below are set (and no chosen pixel's neighbours overlap another's).
            for x in (2..w - 2).step_by(4) {
                let Some((gx, gy)) = pairs.next() else {
                    done = true;
                    break;
                };
                let (l, r) = if gx >= 0 { (0, gx) } else { (-gx, 0) };
                let (u, d) = if gy >= 0 { (0, gy) } else { (-gy, 0) };
                px[w + x - 1] = l as u8;
                px[w + x + 1] = r as u8;
                px[x] = u as u8;
                px[2 * w + x] = d as u8;
            }
            let img = GrayImage::from_vec(w, 3, px).unwrap();
            for b in &binnings {
                row_votes(&img, 1, b, &mut fast).unwrap();
                row_votes_scalar(&img, 1, b, &mut scalar).unwrap();
                assert_eq!(fast, scalar);
                // Where the dispatch picks AVX2, the SSE2 kernel too.
                #[cfg(target_arch = "x86_64")]
                {
                    row_votes_sse2(&img, 1, b, &mut fast).unwrap();
                    assert_eq!(fast, scalar);
                }
            }
        }
    }
}
