//! Integral orientation histograms and HOG blocks of any size, cell layout and aspect at any position
//! (Zhu et al. 2006; the parameter space of thesis sect. 6.3.2).
//!
//! The integral histogram holds, for every pixel corner (x, y) and bin b, the sum of the votes of
//! all pixels above and left of it. Any rectangle's histogram then costs four reads per bin:
//!
//! ```text
//!        x0        x1
//!   y0   A ─────── B        sum over [x0, x1) x [y0, y1) = D - B - C + A
//!        │  rect   │
//!   y1   C ─────── D
//! ```
//!
//! Sums are wrapping `u32` in fixed-point vote units (see `gradient.rs`): the totals of a large image
//! overflow, but the difference of the four corners is exact for any rectangle up to
//! [`MAX_RECT_AREA_PX`] pixels. Spatial interpolation between cells (as in Dalal & Triggs) cannot be
//! done with integral histograms; each pixel votes only into its own cell.
//!
//! **Cell grids.** With a grid of `s` px ([`IntegralHistogram::with_grid`]) the table holds one corner
//! per `s x s` pixel square instead of one per pixel: every rectangle then starts and ends on
//! multiples of `s`, and the table is `s²` times smaller. Its sums are the same as those of the
//! per-pixel table for every aligned rectangle. The detector's models use a 4 px grid (a 640x480
//! table is then 1.2 MB instead of 20 MB, which is what makes a frame's histograms and the
//! rejectors' reads cheap); the ch. 6 classifier `cascades-v1` uses the per-pixel table (`s` = 1).

use crate::error::{Error, Result};
use crate::gradient::{self, Binning, Vote, MAX_RECT_AREA_PX, VOTE_SCALE};
use crate::image::GrayImage;

/// Integral orientation histograms of one image, with buffers reused from frame to frame.
#[derive(Debug, Clone)]
pub struct IntegralHistogram {
    binning: Binning,
    /// The grid: corners every `grid` px.
    grid: usize,
    width: usize,
    height: usize,
    /// (height / grid + 1) rows of (width / grid + 1) corners of `stride` bins each.
    data: Vec<u32>,
    votes: Vec<Vote>,
    row_buf: Vec<u32>,
}

impl IntegralHistogram {
    /// An empty histogram for `binning`; call [`IntegralHistogram::compute`] to fill it.
    pub fn new(binning: Binning) -> Self {
        Self { binning, grid: 1, width: 0, height: 0, data: Vec::new(), votes: Vec::new(), row_buf: Vec::new() }
    }

    /// An empty histogram for `binning` on a grid of `grid_px` pixels (see the module docs).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a grid outside 1..=[`MAX_GRID_PX`].
    pub fn with_grid(binning: Binning, grid_px: usize) -> Result<Self> {
        check_grid(grid_px)?;
        Ok(Self { grid: grid_px, ..Self::new(binning) })
    }

    /// The grid in pixels (1: every pixel corner).
    pub fn grid(&self) -> usize {
        self.grid
    }

    /// The binning the histogram uses.
    pub fn binning(&self) -> &Binning {
        &self.binning
    }

    /// Width of the image it was computed on (0 before the first compute).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height of the image it was computed on.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The raw corner table: `(height + 1) * (width + 1) * stride` wrapping sums, row-major, bins
    /// innermost (padding bins past `bins()` are zero).
    pub fn data(&self) -> &[u32] {
        &self.data
    }

    /// Computes gradients, votes and the integral histogram of `img`. On a grid of `s` px, the
    /// pixels right of the last whole column of cells and below the last whole row are left out.
    ///
    /// # Allocations
    /// Only when `img` is larger than any image before it.
    pub fn compute(&mut self, img: &GrayImage) {
        let (w, h) = (img.width(), img.height());
        let s = self.grid;
        let (cols, rows) = (w / s, h / s);
        let stride = self.binning.stride();
        let row_len = (cols + 1) * stride;
        self.width = w;
        self.height = h;
        self.data.resize((rows + 1) * row_len, 0);
        self.votes.resize(w, Vote::default());
        self.row_buf.resize(cols * stride, 0);
        self.data[..row_len].fill(0);
        let bins = self.binning.bins() as u32;
        for r in 0..rows {
            self.row_buf.fill(0);
            for y in r * s..(r + 1) * s {
                // The row length matches by construction, so this cannot fail.
                if gradient::row_votes(img, y, &self.binning, &mut self.votes).is_err() {
                    return;
                }
                scatter_votes(&self.votes[..cols * s], bins, stride, s, &mut self.row_buf);
            }
            let (done, rest) = self.data.split_at_mut((r + 1) * row_len);
            let prev = &done[r * row_len..];
            let cur = &mut rest[..row_len];
            cur[..stride].fill(0);
            prefix_row(stride, &self.row_buf, &prev[stride..], &mut cur[stride..]);
        }
    }

    /// The corner vector at grid corner (cx, cy) (in grid units).
    #[inline(always)]
    fn corner(&self, cx: usize, cy: usize) -> &[u32] {
        let stride = self.binning.stride();
        let row_len = (self.width / self.grid + 1) * stride;
        &self.data[cy * row_len + cx * stride..][..stride]
    }

    /// Adds the histogram of the rectangle [x0, x1) x [y0, y1) to `out[..bins]`, in gray levels of
    /// gradient magnitude. The rectangle must lie inside the image, on the grid, and be at most
    /// [`MAX_RECT_AREA_PX`] pixels (callers validate; see [`BlockShape`]).
    fn add_rect(&self, x0: usize, y0: usize, x1: usize, y1: usize, out: &mut [f32]) {
        let s = self.grid;
        let (a, b) = (self.corner(x0 / s, y0 / s), self.corner(x1 / s, y0 / s));
        let (c, d) = (self.corner(x0 / s, y1 / s), self.corner(x1 / s, y1 / s));
        for (k, o) in out.iter_mut().enumerate() {
            let units = d[k].wrapping_sub(b[k]).wrapping_sub(c[k]).wrapping_add(a[k]);
            *o += units as f32 / VOTE_SCALE;
        }
    }

    /// Whether the rectangle [x0, x1) x [y0, y1) is non-empty, inside the image's whole cells, and
    /// on the grid.
    fn fits(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> bool {
        let s = self.grid;
        let on_grid = if s.is_power_of_two() {
            // One test for the four: a multiple of a power of two has its low bits clear.
            (x0 | y0 | x1 | y1) & (s - 1) == 0
        } else {
            [x0, y0, x1, y1].iter().all(|v| v % s == 0)
        };
        x0 < x1 && y0 < y1 && x1 <= self.width / s * s && y1 <= self.height / s * s && on_grid
    }

    fn outside(&self, x: usize, y: usize, width: usize, height: usize) -> Error {
        Error::BlockOutside { x, y, width, height, image_width: self.width, image_height: self.height }
    }

    /// The histogram of the rectangle [x0, x1) x [y0, y1), in gray levels of gradient magnitude per
    /// bin, written to `out` (length `bins`).
    ///
    /// # Errors
    /// [`Error::BlockOutside`] if the rectangle is empty, leaves the image or is off the grid,
    /// [`Error::InvalidOption`] if it is larger than [`MAX_RECT_AREA_PX`], [`Error::OutputLength`]
    /// for a wrong `out`.
    pub fn rect(&self, x0: usize, y0: usize, x1: usize, y1: usize, out: &mut [f32]) -> Result<()> {
        if !self.fits(x0, y0, x1, y1) {
            return Err(self.outside(x0, y0, x1.saturating_sub(x0), y1.saturating_sub(y0)));
        }
        if (x1 - x0) * (y1 - y0) > MAX_RECT_AREA_PX {
            return Err(Error::InvalidOption {
                name: "rectangle area",
                value: ((x1 - x0) * (y1 - y0)).to_string(),
                expected: "at most 11,600 px (the exact range of the fixed-point sums)",
            });
        }
        if out.len() != self.binning.bins() {
            return Err(Error::OutputLength {
                what: "rectangle histogram",
                expected: self.binning.bins(),
                actual: out.len(),
            });
        }
        out.fill(0.0);
        self.add_rect(x0, y0, x1, y1, out);
        Ok(())
    }

    /// Checks that the block of `shape` at (x, y) is inside the image and on the grid.
    fn check_block(&self, x: usize, y: usize, shape: &BlockShape) -> Result<()> {
        if !shape.on_grid(self.grid) || !self.fits(x, y, x + shape.width_px, y + shape.height_px) {
            return Err(self.outside(x, y, shape.width_px, shape.height_px));
        }
        Ok(())
    }

    /// The HOG descriptor of the block of `shape` whose top-left corner is at pixel (x, y): the
    /// histograms of its `cells x cells` cells, cells row-major and bins innermost, normalised
    /// together with L2-Hys (L2 norm, clip at [`L2_HYS_CLIP`], renormalise).
    ///
    /// # Errors
    /// [`Error::BlockOutside`] if the block leaves the image or is off the grid
    /// ([`BlockShape::on_grid`]), [`Error::OutputLength`] if
    /// `out.len() != shape.descriptor_len(bins)`.
    pub fn block(&self, x: usize, y: usize, shape: &BlockShape, out: &mut [f32]) -> Result<()> {
        let bins = self.binning.bins();
        let expected = shape.descriptor_len(bins);
        if out.len() != expected {
            return Err(Error::OutputLength { what: "HOG block descriptor", expected, actual: out.len() });
        }
        self.check_block(x, y, shape)?;
        self.raw_block(x, y, shape, out);
        out.iter_mut().for_each(|v| *v /= VOTE_SCALE);
        l2_hys(out);
        Ok(())
    }

    /// The cell histograms of a checked block in vote units (not divided by [`VOTE_SCALE`]).
    /// Neighbouring cells share corners, so the (cells + 1)² corners are located once.
    #[inline(always)]
    fn raw_block(&self, x: usize, y: usize, shape: &BlockShape, out: &mut [f32]) {
        let bins = self.binning.bins();
        let stride = self.binning.stride();
        let s = self.grid;
        let row_len = (self.width / s + 1) * stride;
        let c = shape.cells;
        let (mut xs, mut ys) = ([0usize; 5], [0usize; 5]);
        for j in 0..=c {
            xs[j] = (x + j * shape.width_px / c) / s * stride;
            ys[j] = (y + j * shape.height_px / c) / s * row_len;
        }
        for cy in 0..c {
            for cx in 0..c {
                let a = &self.data[ys[cy] + xs[cx]..][..bins];
                let b = &self.data[ys[cy] + xs[cx + 1]..][..bins];
                let cc = &self.data[ys[cy + 1] + xs[cx]..][..bins];
                let d = &self.data[ys[cy + 1] + xs[cx + 1]..][..bins];
                let o = &mut out[(cy * c + cx) * bins..][..bins];
                for k in 0..bins {
                    o[k] = d[k].wrapping_sub(b[k]).wrapping_sub(cc[k]).wrapping_add(a[k]) as f32;
                }
            }
        }
    }

    /// `weights · block(x, y, shape)`: a linear rejector's response, without writing the normalised
    /// descriptor. Equal to the dot product with [`IntegralHistogram::block`]'s descriptor up to
    /// float rounding; `buf` holds the raw cell histograms (length `shape.descriptor_len(bins)`,
    /// like `weights`).
    ///
    /// # Errors
    /// As [`IntegralHistogram::block`], for `buf` and for `weights`.
    pub fn block_dot(&self, x: usize, y: usize, shape: &BlockShape, weights: &[f32], buf: &mut [f32]) -> Result<f32> {
        let expected = shape.descriptor_len(self.binning.bins());
        if buf.len() != expected || weights.len() != expected {
            let actual = if buf.len() != expected { buf.len() } else { weights.len() };
            return Err(Error::OutputLength { what: "HOG block weights", expected, actual });
        }
        self.check_block(x, y, shape)?;
        self.raw_block(x, y, shape, buf);
        // L2-Hys folded into the dot product: u = v / n, clipped; the clipped vector is rescaled
        // to |u| = |v| / n, so w·desc = (w·clip(u)) · sqrt(|u|² / |clip(u)|²).
        // In vote units, so ε is too.
        let sq: f32 = buf.iter().map(|v| v * v).sum();
        let eps = L2_HYS_EPS * VOTE_SCALE;
        let n = (sq + eps * eps).sqrt();
        let inv = 1.0 / n;
        let (mut dot, mut after) = (0.0f32, 0.0f32);
        for (v, w) in buf.iter().zip(weights) {
            let u = (v * inv).min(L2_HYS_CLIP);
            after += u * u;
            dot += w * u;
        }
        let before = sq * inv * inv;
        Ok(if after > 0.0 { dot * (before / after).sqrt() } else { 0.0 })
    }

    /// Per-cell histograms over a grid of `cell_px`-pixel square cells covering the image from its
    /// top-left corner (partial cells at the right and bottom are left out), written to `out`: cells
    /// row-major, bins innermost, in gray levels of gradient magnitude. Returns the grid's
    /// (columns, rows).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a cell size of 0, not a multiple of the histogram's grid, or
    /// with more than [`MAX_RECT_AREA_PX`] pixels; [`Error::OutputLength`] if `out.len()` is not
    /// columns * rows * bins.
    pub fn cell_grid(&self, cell_px: usize, out: &mut [f32]) -> Result<(usize, usize)> {
        if cell_px == 0 || cell_px % self.grid != 0 || cell_px * cell_px > MAX_RECT_AREA_PX {
            return Err(Error::InvalidOption {
                name: "cell_px",
                value: cell_px.to_string(),
                expected: "1..=107 px, a multiple of the histogram's grid",
            });
        }
        let (cols, rows) = (self.width / cell_px, self.height / cell_px);
        let bins = self.binning.bins();
        if out.len() != cols * rows * bins {
            return Err(Error::OutputLength { what: "cell grid", expected: cols * rows * bins, actual: out.len() });
        }
        out.fill(0.0);
        for r in 0..rows {
            for c in 0..cols {
                let dst = &mut out[(r * cols + c) * bins..][..bins];
                self.add_rect(c * cell_px, r * cell_px, (c + 1) * cell_px, (r + 1) * cell_px, dst);
            }
        }
        Ok((cols, rows))
    }
}

/// The largest grid accepted, in pixels.
pub const MAX_GRID_PX: usize = 16;

fn check_grid(grid_px: usize) -> Result<()> {
    if !(1..=MAX_GRID_PX).contains(&grid_px) {
        return Err(Error::InvalidOption {
            name: "grid_px",
            value: grid_px.to_string(),
            expected: "a histogram grid of 1..=16 px",
        });
    }
    Ok(())
}

/// Adds `votes` into the zeroed-per-row `row_buf`: pixel x into cell slot x / `grid` (one `stride`
/// slot per cell).
fn scatter_votes(votes: &[Vote], bins: u32, stride: usize, grid: usize, row_buf: &mut [u32]) {
    // Pixel i of every cell, then pixel i + 1 of every cell: consecutive adds go to different
    // cells, so a pixel does not wait on the store of its neighbour's vote into the same bin (the
    // order of wrapping adds does not change the sums).
    for i in 0..grid {
        for (cell, slot) in votes.chunks_exact(grid).zip(row_buf.chunks_exact_mut(stride)) {
            let v = &cell[i];
            // Bins come from `Binning::vote`, so both indices are below `bins <= stride`.
            let b0 = v.bin as usize;
            let b1 = if v.bin + 1 == bins { 0 } else { b0 + 1 };
            slot[b0] = slot[b0].wrapping_add(v.w0);
            slot[b1] = slot[b1].wrapping_add(v.w1);
        }
    }
}

/// Adds one row of cell votes into the integral table: `cur[x] = prev[x] + Σ_{x' ≤ x} row_buf(x')`,
/// per bin, with `stride` bins per corner (both slices start at corner x = 1). Keeping the scatter
/// out of the running sum lets the sum live in registers (scattering into it directly stalls every
/// pixel on store-to-load forwarding).
fn prefix_row(stride: usize, row_buf: &[u32], prev: &[u32], cur: &mut [u32]) {
    #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
    simd::prefix_row(stride, row_buf, prev, cur);
    #[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))]
    prefix_row_scalar(stride, row_buf, prev, cur);
}

/// The scalar running sum, dispatched on the stride so that the per-pixel loop works on fixed-size
/// arrays, which the compiler unrolls and (natively) vectorises.
#[cfg_attr(all(target_arch = "wasm32", target_feature = "simd128", not(test)), allow(dead_code))]
fn prefix_row_scalar(stride: usize, row_buf: &[u32], prev: &[u32], cur: &mut [u32]) {
    match stride {
        4 => prefix_row_fixed::<4>(row_buf, prev, cur),
        8 => prefix_row_fixed::<8>(row_buf, prev, cur),
        12 => prefix_row_fixed::<12>(row_buf, prev, cur),
        16 => prefix_row_fixed::<16>(row_buf, prev, cur),
        20 => prefix_row_fixed::<20>(row_buf, prev, cur),
        24 => prefix_row_fixed::<24>(row_buf, prev, cur),
        28 => prefix_row_fixed::<28>(row_buf, prev, cur),
        _ => prefix_row_fixed::<32>(row_buf, prev, cur),
    }
}

#[cfg_attr(all(target_arch = "wasm32", target_feature = "simd128", not(test)), allow(dead_code))]
fn prefix_row_fixed<const S: usize>(row_buf: &[u32], prev: &[u32], cur: &mut [u32]) {
    let mut run = [0u32; S];
    for ((r, p), c) in row_buf.chunks_exact(S).zip(prev.chunks_exact(S)).zip(cur.chunks_exact_mut(S)) {
        for k in 0..S {
            run[k] = run[k].wrapping_add(r[k]);
            c[k] = p[k].wrapping_add(run[k]);
        }
    }
}

#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
mod simd {
    //! The running sum of a row with 128-bit lanes, four bins at a time.
    use core::arch::wasm32::*;

    #[inline(always)]
    fn load(s: &[u32], i: usize) -> v128 {
        let s = &s[i..i + 4];
        // SAFETY: the slice above is 4 in-bounds u32s (16 bytes); wasm loads need no alignment.
        #[allow(unsafe_code)]
        unsafe {
            v128_load(s.as_ptr().cast())
        }
    }

    #[inline(always)]
    fn store(d: &mut [u32], i: usize, v: v128) {
        let d = &mut d[i..i + 4];
        // SAFETY: as in `load`, 16 in-bounds bytes.
        #[allow(unsafe_code)]
        unsafe {
            v128_store(d.as_mut_ptr().cast(), v)
        }
    }

    pub(super) fn prefix_row(stride: usize, row_buf: &[u32], prev: &[u32], cur: &mut [u32]) {
        let lanes = stride / 4;
        let mut run = [u32x4_splat(0); crate::gradient::MAX_BINS / 4];
        for base in (0..row_buf.len()).step_by(stride) {
            for (l, r) in run.iter_mut().take(lanes).enumerate() {
                let i = base + l * 4;
                *r = i32x4_add(*r, load(row_buf, i));
                store(cur, i, i32x4_add(load(prev, i), *r));
            }
        }
    }
}

/// L2-Hys clipping threshold (Dalal & Triggs 2005).
pub const L2_HYS_CLIP: f32 = 0.2;

/// The ε of L2-Hys normalisation, in gray levels of gradient magnitude: a block with less total
/// gradient than this is mostly quantisation noise, and ε keeps it near zero instead of blowing it up
/// to unit length.
pub const L2_HYS_EPS: f32 = 1.0;

/// Normalises `v` in place with L2-Hys: u = v / sqrt(|v|² + ε²), clip u at [`L2_HYS_CLIP`], and
/// rescale the clipped vector back to |u|. For a block with real structure |u| ≈ 1 and this is the
/// usual unit-length L2-Hys; for a block with about ε of gradient or less the descriptor stays as
/// short as ε made it, instead of being blown up to unit length by the second normalisation.
pub fn l2_hys(v: &mut [f32]) {
    let sq = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>();
    let n = (sq(v) + L2_HYS_EPS * L2_HYS_EPS).sqrt();
    let mut before = 0.0;
    for x in v.iter_mut() {
        *x /= n;
        before += *x * *x;
        *x = x.min(L2_HYS_CLIP);
    }
    let after = sq(v);
    if after > 0.0 {
        let k = (before / after).sqrt();
        v.iter_mut().for_each(|x| *x *= k);
    }
}

/// The aspect ratio width:height of a HOG block (thesis sect. 6.3.2: A = {(1,1), (1,2), (2,1)}).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BlockAspect {
    /// 1:1, height = width.
    Square,
    /// 1:2, height = 2 x width.
    Tall,
    /// 2:1, height = width / 2.
    Wide,
}

/// Options for [`BlockShape::from_options`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockShapeOptions {
    /// Block width in pixels (the thesis samples 16, 24 and 32).
    pub width_px: usize,
    /// Cells per side: 2 (2x2) or 3 (3x3) in the thesis; 1..=4 accepted.
    pub cells: usize,
    /// Width to height ratio.
    pub aspect: BlockAspect,
}

/// A validated HOG block shape. Cells split the block as evenly as integer pixels allow: cell column
/// j spans [j·W/c, (j+1)·W/c) (integer division), so a 16 px block of 3 cells has cells of 5, 5 and
/// 6 px.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BlockShape {
    width_px: usize,
    height_px: usize,
    cells: usize,
    /// Bit g is set when the shape is on a g px grid ([`BlockShape::on_grid`]), for g < 32:
    /// computed once, since every block read checks it.
    grids: u32,
}

/// The largest block side accepted, in pixels.
pub const MAX_BLOCK_SIDE_PX: usize = 128;

impl BlockShape {
    /// Validates `options`.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] if the cell count is outside 1..=4, a side is outside
    /// cells..=[`MAX_BLOCK_SIDE_PX`] (each cell at least a pixel), or the area is above
    /// [`MAX_RECT_AREA_PX`].
    pub fn from_options(options: &BlockShapeOptions) -> Result<Self> {
        let cells = options.cells;
        if !(1..=4).contains(&cells) {
            return Err(Error::InvalidOption {
                name: "cells",
                value: cells.to_string(),
                expected: "1..=4 cells per side",
            });
        }
        let w = options.width_px;
        let h = match options.aspect {
            BlockAspect::Square => w,
            BlockAspect::Tall => w.saturating_mul(2),
            BlockAspect::Wide => w / 2,
        };
        if w < cells || h < cells || w > MAX_BLOCK_SIDE_PX || h > MAX_BLOCK_SIDE_PX || w * h > MAX_RECT_AREA_PX {
            return Err(Error::InvalidOption {
                name: "width_px",
                value: format!("{w} (block {w}x{h} px, {cells}x{cells} cells)"),
                expected: "sides of at least one pixel per cell and at most 128 px, area at most 11,600 px",
            });
        }
        Ok(Self::with_sides(w, h, cells))
    }

    /// A shape of valid sides and cells, with its grid bits.
    fn with_sides(width_px: usize, height_px: usize, cells: usize) -> Self {
        let mut shape = Self { width_px, height_px, cells, grids: 0 };
        shape.grids = (1..32).filter(|&g| shape.on_grid_slow(g)).fold(0, |bits, g| bits | 1 << g);
        shape
    }

    /// The 18 shapes of the thesis's parameter space Ψ = W x B x A (sect. 6.3.2).
    pub fn thesis_space() -> impl Iterator<Item = BlockShape> {
        [16, 24, 32].into_iter().flat_map(|width_px| {
            [2, 3].into_iter().flat_map(move |cells| {
                [BlockAspect::Square, BlockAspect::Tall, BlockAspect::Wide].into_iter().map(move |aspect| {
                    // Every member of Ψ is valid by construction.
                    let (w, h) = match aspect {
                        BlockAspect::Square => (width_px, width_px),
                        BlockAspect::Tall => (width_px, 2 * width_px),
                        BlockAspect::Wide => (width_px, width_px / 2),
                    };
                    BlockShape::with_sides(w, h, cells)
                })
            })
        })
    }

    /// The members of Ψ whose cells all start and end on a grid of `grid_px` pixels, so that a
    /// histogram on that grid can read them ([`IntegralHistogram::with_grid`]). On the 4 px grid
    /// of the detector's models that is 11 of the 18: every 2x2 block but the 24x12 one, and the
    /// 3x3 blocks of width 24.
    pub fn thesis_space_on_grid(grid_px: usize) -> impl Iterator<Item = BlockShape> {
        Self::thesis_space().filter(move |s| s.on_grid(grid_px))
    }

    /// Whether every cell boundary of the block (placed at a multiple of `grid_px`) falls on a
    /// multiple of `grid_px`.
    pub fn on_grid(&self, grid_px: usize) -> bool {
        if grid_px < 32 {
            return self.grids >> grid_px & 1 == 1;
        }
        self.on_grid_slow(grid_px)
    }

    fn on_grid_slow(&self, grid_px: usize) -> bool {
        let c = self.cells;
        grid_px > 0
            && (0..=c).all(|j| (j * self.width_px / c) % grid_px == 0 && (j * self.height_px / c) % grid_px == 0)
    }

    /// Width in pixels.
    pub fn width_px(&self) -> usize {
        self.width_px
    }

    /// Height in pixels.
    pub fn height_px(&self) -> usize {
        self.height_px
    }

    /// Cells per side.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// Length of the descriptor with `bins` orientation bins: cells² x bins.
    pub fn descriptor_len(&self, bins: usize) -> usize {
        self.cells * self.cells * bins
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradient::BinningOptions;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    fn binning(bins: usize, signed: bool) -> Binning {
        Binning::from_options(&BinningOptions { bins, signed }).unwrap()
    }

    fn noise(w: usize, h: usize, seed: u32) -> GrayImage {
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        let data = (0..w * h)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                (s >> 24) as u8
            })
            .collect();
        GrayImage::from_vec(w, h, data).unwrap()
    }

    /// The plain reference: cell histograms by direct summation over pixels with f64 atan2 and exact
    /// (unquantised) votes, then L2-Hys in f64.
    fn reference_block(img: &GrayImage, x: usize, y: usize, shape: &BlockShape, bins: usize, signed: bool) -> Vec<f64> {
        let range = if signed { std::f64::consts::TAU } else { std::f64::consts::PI };
        let bw = range / bins as f64;
        let c = shape.cells();
        let mut out = vec![0.0f64; c * c * bins];
        for py in y..y + shape.height_px() {
            for px in x..x + shape.width_px() {
                let (gx, gy) = gradient::gradient_at(img, px, py);
                let (gx, gy) = (f64::from(gx), f64::from(gy));
                let m = (gx * gx + gy * gy).sqrt();
                let mut a = gy.atan2(gx);
                if a < 0.0 {
                    a += range;
                }
                let p = a / bw - 0.5;
                let f = p.floor();
                let frac = p - f;
                let b0 = (f as i64).rem_euclid(bins as i64) as usize;
                let b1 = (b0 + 1) % bins;
                // Which cell: the one whose integer span holds the pixel.
                let cx = (0..c).find(|&j| px - x < (j + 1) * shape.width_px() / c).unwrap();
                let cy = (0..c).find(|&j| py - y < (j + 1) * shape.height_px() / c).unwrap();
                let cell = &mut out[(cy * c + cx) * bins..][..bins];
                cell[b0] += m * (1.0 - frac);
                cell[b1] += m * frac;
            }
        }
        let eps = f64::from(L2_HYS_EPS);
        let sq = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
        let n = (sq(&out) + eps * eps).sqrt();
        out.iter_mut().for_each(|x| *x /= n);
        let before = sq(&out);
        out.iter_mut().for_each(|x| *x = x.min(f64::from(L2_HYS_CLIP)));
        let after = sq(&out);
        if after > 0.0 {
            out.iter_mut().for_each(|x| *x *= (before / after).sqrt());
        }
        out
    }

    #[test]
    fn blocks_match_the_reference_for_every_thesis_shape() {
        let img = noise(80, 90, 7);
        for (bins, signed) in [(9, false), (8, true), (18, true)] {
            let b = binning(bins, signed);
            let mut ih = IntegralHistogram::new(b);
            ih.compute(&img);
            for shape in BlockShape::thesis_space() {
                for (x, y) in [(0, 0), (5, 3), (80 - shape.width_px(), 90 - shape.height_px())] {
                    let mut got = vec![0.0; shape.descriptor_len(bins)];
                    ih.block(x, y, &shape, &mut got).unwrap();
                    let want = reference_block(&img, x, y, &shape, bins, signed);
                    for (g, w) in got.iter().zip(&want) {
                        assert!((f64::from(*g) - w).abs() < 1e-5, "{shape:?} at ({x},{y}) bins {bins}: {g} vs {w}");
                    }
                }
            }
        }
    }

    #[test]
    fn rect_sums_are_exact_on_large_images_despite_wrapping() {
        // A 1024x1024 image of maximal gradients overflows u32 totals many times over; rectangle
        // sums must still equal direct sums of the votes.
        let data = (0..1024 * 1024).map(|i| if (i / 1024 + i % 1024) % 2 == 0 { 0 } else { 255 }).collect();
        let img = GrayImage::from_vec(1024, 1024, data).unwrap();
        let b = binning(9, false);
        let mut ih = IntegralHistogram::new(b);
        ih.compute(&img);
        let (x0, y0, x1, y1) = (900, 950, 1000, 1024);
        let mut want = [0u64; 9];
        let mut row = vec![Vote::default(); 1024];
        for y in y0..y1 {
            gradient::row_votes_scalar(&img, y, &b, &mut row).unwrap();
            for v in &row[x0..x1] {
                want[v.bin as usize] += u64::from(v.w0);
                want[((v.bin + 1) % 9) as usize] += u64::from(v.w1);
            }
        }
        let mut got = [0.0f32; 9];
        ih.rect(x0, y0, x1, y1, &mut got).unwrap();
        for (g, w) in got.iter().zip(want) {
            assert_eq!(*g, w as f32 / VOTE_SCALE);
        }
    }

    #[test]
    fn a_vertical_edge_fills_the_horizontal_gradient_bins() {
        // Left half 0, right half 200: gradient (200, 0) on the two columns either side of the edge,
        // angle 0, split evenly between bins 8 and 0 of 9 unsigned bins; 100 per pixel each.
        let data = (0..16 * 16).map(|i| if i % 16 < 8 { 0 } else { 200 }).collect();
        let img = GrayImage::from_vec(16, 16, data).unwrap();
        let mut ih = IntegralHistogram::new(binning(9, false));
        ih.compute(&img);
        let mut h = [0.0f32; 9];
        ih.rect(0, 0, 16, 16, &mut h).unwrap();
        // Two columns x 16 rows x 200 gray levels, half in each bin.
        assert_eq!(h[0], 16.0 * 2.0 * 100.0);
        assert_eq!(h[8], 16.0 * 2.0 * 100.0);
        assert!(h[1..8].iter().all(|&v| v == 0.0));
        // The 2x2-cell block: only the cells touching the edge columns (7 and 8) see anything, all of
        // it in bins 0 and 8.
        let shape =
            BlockShape::from_options(&BlockShapeOptions { width_px: 16, cells: 2, aspect: BlockAspect::Square })
                .unwrap();
        let mut d = vec![0.0; 36];
        ih.block(0, 0, &shape, &mut d).unwrap();
        for cell in d.chunks(9) {
            // Each cell holds one edge column: 8 equal values in all, so 1/sqrt(8) each after L2-Hys.
            assert!((cell[0] - 8f32.sqrt().recip()).abs() < 1e-4 && cell[0] == cell[8], "{cell:?}");
            assert!(cell[1..8].iter().all(|&v| v == 0.0));
        }
    }

    #[test]
    fn flat_images_give_zero_descriptors() {
        let img = GrayImage::from_vec(32, 32, vec![128; 1024]).unwrap();
        let mut ih = IntegralHistogram::new(binning(9, false));
        ih.compute(&img);
        let shape = BlockShape::thesis_space().next().unwrap();
        let mut d = vec![1.0; shape.descriptor_len(9)];
        ih.block(3, 3, &shape, &mut d).unwrap();
        assert!(d.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn l2_hys_clips_and_normalises() {
        // [100, 0, 0, 1] -> about [1, 0, 0, 0.01] -> clipped [0.2, 0, 0, 0.01] -> back to length 1.
        let mut v = vec![100.0, 0.0, 0.0, 1.0];
        l2_hys(&mut v);
        let n: f32 = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 1e-4, "{v:?}");
        assert!((v[3] / v[0] - 0.05).abs() < 1e-5, "{v:?}");
        // A block with a tenth of ε in gradient stays short.
        let mut faint = vec![0.1, 0.0, 0.0, 0.0];
        l2_hys(&mut faint);
        assert!(faint[0] < 0.11 && faint[0] > 0.09, "{faint:?}");
    }

    #[test]
    fn out_of_range_blocks_and_bad_buffers_are_errors() {
        let img = noise(40, 40, 1);
        let mut ih = IntegralHistogram::new(binning(9, false));
        ih.compute(&img);
        let shape =
            BlockShape::from_options(&BlockShapeOptions { width_px: 32, cells: 2, aspect: BlockAspect::Tall }).unwrap();
        let mut d = vec![0.0; 36];
        assert!(matches!(ih.block(0, 0, &shape, &mut d), Err(Error::BlockOutside { height: 64, .. })));
        let square =
            BlockShape::from_options(&BlockShapeOptions { width_px: 32, cells: 2, aspect: BlockAspect::Square })
                .unwrap();
        assert!(ih.block(8, 8, &square, &mut d).is_ok());
        assert!(matches!(ih.block(9, 0, &square, &mut d), Err(Error::BlockOutside { .. })));
        assert!(matches!(ih.block(0, 0, &square, &mut d[..35]), Err(Error::OutputLength { .. })));
        assert!(ih.rect(5, 5, 5, 9, &mut [0.0; 9]).is_err());
        assert!(ih.cell_grid(0, &mut []).is_err());
        for (width_px, cells) in [(16, 0), (16, 5), (1, 2), (200, 2)] {
            assert!(
                BlockShape::from_options(&BlockShapeOptions { width_px, cells, aspect: BlockAspect::Square }).is_err()
            );
        }
        assert!(
            BlockShape::from_options(&BlockShapeOptions { width_px: 3, cells: 2, aspect: BlockAspect::Wide }).is_err()
        );
    }

    #[test]
    fn thesis_space_has_eighteen_valid_shapes() {
        let shapes: Vec<_> = BlockShape::thesis_space().collect();
        assert_eq!(shapes.len(), 18);
        for s in &shapes {
            let aspect = match s.height_px() * 2 / s.width_px() {
                2 => BlockAspect::Square,
                4 => BlockAspect::Tall,
                _ => BlockAspect::Wide,
            };
            let opts = BlockShapeOptions { width_px: s.width_px(), cells: s.cells(), aspect };
            assert_eq!(BlockShape::from_options(&opts).unwrap(), *s);
        }
    }

    #[test]
    fn dispatched_kernels_build_the_same_table_as_the_scalar_ones() {
        // In a simd128 build this compares the SIMD votes and row accumulation against the scalar
        // code; elsewhere both sides are scalar.
        let img = noise(37, 21, 11);
        for b in [binning(9, false), binning(12, true), binning(32, true)] {
            let mut ih = IntegralHistogram::new(b);
            ih.compute(&img);
            let stride = b.stride();
            let row_len = 38 * stride;
            let mut table = vec![0u32; 22 * row_len];
            let mut votes = vec![Vote::default(); 37];
            for y in 0..21 {
                gradient::row_votes_scalar(&img, y, &b, &mut votes).unwrap();
                let (done, rest) = table.split_at_mut((y + 1) * row_len);
                let mut buf = vec![0u32; 37 * stride];
                scatter_votes(&votes, b.bins() as u32, stride, 1, &mut buf);
                prefix_row_scalar(stride, &buf, &done[y * row_len + stride..], &mut rest[stride..row_len]);
            }
            assert_eq!(ih.data(), &table[..]);
        }
    }

    #[test]
    fn cell_grid_sums_match_rects() {
        let img = noise(50, 34, 3);
        let mut ih = IntegralHistogram::new(binning(9, true));
        ih.compute(&img);
        let mut grid = vec![0.0; 6 * 4 * 9];
        assert_eq!(ih.cell_grid(8, &mut grid).unwrap(), (6, 4));
        let mut r = [0.0; 9];
        ih.rect(16, 8, 24, 16, &mut r).unwrap();
        assert_eq!(&grid[(6 + 2) * 9..][..9], &r);
    }

    #[test]
    fn a_grid_table_sums_aligned_rectangles_like_the_pixel_table() {
        // 50x34 on a 4 px grid: 12 x 8 whole cells, the last 2 columns and rows left out.
        let img = noise(50, 34, 9);
        let b = binning(9, false);
        let mut fine = IntegralHistogram::new(b);
        fine.compute(&img);
        let mut coarse = IntegralHistogram::with_grid(b, 4).unwrap();
        coarse.compute(&img);
        assert_eq!((coarse.grid(), coarse.data().len()), (4, 13 * 9 * b.stride()));
        let (mut a, mut c) = ([0.0; 9], [0.0; 9]);
        for (x0, y0, x1, y1) in [(0, 0, 48, 32), (4, 8, 12, 28), (44, 28, 48, 32), (20, 0, 24, 4)] {
            fine.rect(x0, y0, x1, y1, &mut a).unwrap();
            coarse.rect(x0, y0, x1, y1, &mut c).unwrap();
            assert_eq!(a, c, "({x0}, {y0}, {x1}, {y1})");
        }
        // Off the grid, or into the left-out strip: errors.
        for (x0, y0, x1, y1) in [(2, 0, 8, 8), (0, 0, 8, 6), (0, 0, 50, 8), (0, 0, 8, 34)] {
            assert!(matches!(coarse.rect(x0, y0, x1, y1, &mut c), Err(Error::BlockOutside { .. })));
        }
        let shape =
            BlockShape::from_options(&BlockShapeOptions { width_px: 16, cells: 3, aspect: BlockAspect::Square })
                .unwrap();
        let mut d = vec![0.0; 81];
        assert!(!shape.on_grid(4) && shape.on_grid(1));
        assert!(coarse.block(0, 0, &shape, &mut d).is_err());
        assert!(fine.block(0, 0, &shape, &mut d).is_ok());
        let mut cells = vec![0.0; 6 * 4 * 9];
        assert_eq!(coarse.cell_grid(8, &mut cells).unwrap(), (6, 4));
        assert!(coarse.cell_grid(6, &mut cells).is_err());
        assert!(IntegralHistogram::with_grid(b, 0).is_err() && IntegralHistogram::with_grid(b, 17).is_err());
        assert_eq!(BlockShape::thesis_space_on_grid(4).count(), 11);
        assert_eq!(BlockShape::thesis_space_on_grid(1).count(), 18);
    }

    #[test]
    fn block_dot_is_the_dot_product_with_the_descriptor() {
        let img = noise(96, 160, 4);
        let b = binning(9, false);
        for grid in [1, 4] {
            let mut ih = IntegralHistogram::with_grid(b, grid).unwrap();
            ih.compute(&img);
            for (k, shape) in BlockShape::thesis_space_on_grid(grid).enumerate() {
                let len = shape.descriptor_len(9);
                let weights: Vec<f32> = (0..len).map(|i| ((i * 7 + k) % 11) as f32 / 5.0 - 1.0).collect();
                let (mut d, mut buf) = (vec![0.0; len], vec![0.0; len]);
                let (x, y) = (8 * (k % 5), 8 * (k % 12));
                ih.block(x, y, &shape, &mut d).unwrap();
                let want: f32 = d.iter().zip(&weights).map(|(a, b)| a * b).sum();
                let got = ih.block_dot(x, y, &shape, &weights, &mut buf).unwrap();
                assert!((want - got).abs() < 1e-5, "{shape:?} at ({x}, {y}): {want} vs {got}");
            }
            // A flat image gives zero, and bad buffers are errors.
            let mut flat = IntegralHistogram::with_grid(b, grid).unwrap();
            flat.compute(&GrayImage::from_vec(32, 32, vec![7; 1024]).unwrap());
            let shape = BlockShape::thesis_space_on_grid(grid).next().unwrap();
            let mut buf = vec![0.0; shape.descriptor_len(9)];
            assert_eq!(flat.block_dot(0, 0, &shape, &buf.clone(), &mut buf).unwrap(), 0.0);
            assert!(flat.block_dot(0, 0, &shape, &[1.0], &mut buf).is_err());
            assert!(flat.block_dot(24, 0, &shape, &buf.clone(), &mut buf).is_err());
        }
    }
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod properties {
    use super::*;
    use crate::gradient::BinningOptions;
    use proptest::prelude::*;

    fn shapes() -> impl Strategy<Value = BlockShape> {
        (0usize..18).prop_map(|i| BlockShape::thesis_space().nth(i).unwrap())
    }

    proptest! {
        #[test]
        fn descriptor_length_and_range(shape in shapes(), bins in 2usize..=32, signed: bool,
                                       seed: u64, dx in 0usize..8, dy in 0usize..8) {
            let (w, h) = (shape.width_px() + 8, shape.height_px() + 8);
            let mut s = seed | 1;
            let data = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 56) as u8 }).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let mut ih = IntegralHistogram::new(Binning::from_options(&BinningOptions { bins, signed }).unwrap());
            ih.compute(&img);
            let mut d = vec![0.0; shape.descriptor_len(bins)];
            prop_assert_eq!(d.len(), shape.cells() * shape.cells() * bins);
            ih.block(dx, dy, &shape, &mut d).unwrap();
            let n: f32 = d.iter().map(|v| v * v).sum::<f32>().sqrt();
            prop_assert!(d.iter().all(|v| v.is_finite() && *v >= 0.0));
            prop_assert!(n <= 1.0 + 1e-4);
        }

        #[test]
        fn invariant_to_a_brightness_offset(shape in shapes(), offset in 1u8..=55, seed: u64) {
            let (w, h) = (shape.width_px() + 4, shape.height_px() + 4);
            let mut s = seed | 1;
            let data: Vec<u8> = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; ((s >> 56) % 200) as u8 }).collect();
            let brighter: Vec<u8> = data.iter().map(|v| v + offset).collect();
            let b = Binning::from_options(&BinningOptions::default()).unwrap();
            let mut d0 = vec![0.0; shape.descriptor_len(9)];
            let mut d1 = d0.clone();
            let mut ih = IntegralHistogram::new(b);
            ih.compute(&GrayImage::from_vec(w, h, data).unwrap());
            ih.block(2, 2, &shape, &mut d0).unwrap();
            ih.compute(&GrayImage::from_vec(w, h, brighter).unwrap());
            ih.block(2, 2, &shape, &mut d1).unwrap();
            prop_assert_eq!(d0, d1);
        }
    }
}
