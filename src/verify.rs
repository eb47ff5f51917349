//! Window verification: a dense linear HOG template (Dalal and Triggs' descriptor: 16 px blocks of
//! 2x2 cells every 8 px over the 96x160 window) that re-scores the windows the cascades propose.
//!
//! The cascades of ch. 6-7 are trained to tell poses apart, and each of their rejectors reads one
//! block; measured on held-out TUD and LSP photos, their saliency ranks a person's legs at the wrong
//! scale, or a cluttered background, about as high as a person (see the model card). The thesis's
//! detector has no second stage; this one keeps the cascades for what they do well (proposing
//! windows and voting the pose) and ranks their proposals with one linear template over the whole
//! window, which reads every block of it and is trained on real people against the cascades' own
//! false detections (`cascade-pose train verifier`). It costs [`Verifier::blocks`] block reads a
//! candidate, against about 35 a window for the scan.
//!
//! The template's margin `m` becomes a probability `p = 1 / (1 + exp(-(a m + b)))` (Platt's
//! scaling, fitted on windows the SVM was not trained on), and the detector's score is
//! `sqrt(saliency · p)`: both must agree. `box_scale` is how much taller a person is than the
//! window's body box when the cascades find them, measured on the training photos, and corrects the
//! boxes and joints the detector reports.

use crate::error::{Error, Result};
use crate::hog::{BlockAspect, BlockShape, BlockShapeOptions, IntegralHistogram};
use crate::window::{WINDOW_HEIGHT_PX, WINDOW_WIDTH_PX};

/// Block side in pixels.
pub const BLOCK_PX: usize = 16;
/// Cells per block side.
pub const BLOCK_CELLS: usize = 2;
/// Block stride in pixels (half a block: the blocks overlap, as in Dalal and Triggs).
pub const BLOCK_STRIDE_PX: usize = 8;
/// Blocks across the window.
pub const BLOCKS_X: usize = (WINDOW_WIDTH_PX - BLOCK_PX) / BLOCK_STRIDE_PX + 1;
/// Blocks down the window.
pub const BLOCKS_Y: usize = (WINDOW_HEIGHT_PX - BLOCK_PX) / BLOCK_STRIDE_PX + 1;

/// The block shape of the template.
pub fn block_shape() -> BlockShape {
    // 16 px, 2 cells, square: always valid.
    BlockShape::from_options(&BlockShapeOptions { width_px: BLOCK_PX, cells: BLOCK_CELLS, aspect: BlockAspect::Square })
        .unwrap_or_else(|_| unreachable!("16 px blocks of 2x2 cells are valid"))
}

/// A validated window verifier.
#[derive(Debug, Clone, PartialEq)]
pub struct Verifier {
    bins: usize,
    weights: Vec<f32>,
    bias: f32,
    platt: (f32, f32),
    box_scale: f32,
}

impl Verifier {
    /// Values per block for `bins` orientation bins.
    pub fn block_len(bins: usize) -> usize {
        BLOCK_CELLS * BLOCK_CELLS * bins
    }

    /// Blocks the template reads.
    pub fn blocks() -> usize {
        BLOCKS_X * BLOCKS_Y
    }

    /// The feature length for `bins` bins.
    pub fn dims(bins: usize) -> usize {
        Self::blocks() * Self::block_len(bins)
    }

    /// A verifier from its parts: the template `weights` (blocks row by row, each block's cells and
    /// bins in [`IntegralHistogram::block`] order), the SVM bias, Platt's `(a, b)` and the box
    /// scale.
    ///
    /// # Errors
    /// [`Error::Malformed`] for weights of the wrong length for `bins` (1..=32), a value that is
    /// not finite, Platt's `a` not positive (a larger margin must mean a person more likely) or a
    /// box scale outside [0.5, 2].
    pub fn new(bins: usize, weights: Vec<f32>, bias: f32, platt: (f32, f32), box_scale: f32) -> Result<Self> {
        let bad = |reason: String| Err(Error::Malformed { reason: format!("window verifier: {reason}") });
        if !(1..=32).contains(&bins) || weights.len() != Self::dims(bins) {
            return bad(format!("{} weights for {bins} bins, expected {}", weights.len(), Self::dims(bins.max(1))));
        }
        if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
            return bad(format!("weight {i} is not finite"));
        }
        if !(bias.is_finite() && platt.1.is_finite() && platt.0.is_finite() && platt.0 > 0.0) {
            return bad(format!("bias {bias} and Platt scaling ({}, {}) must be finite, a > 0", platt.0, platt.1));
        }
        if !(0.5..=2.0).contains(&box_scale) {
            return bad(format!("box scale {box_scale} outside [0.5, 2]"));
        }
        Ok(Self { bins, weights, bias, platt, box_scale })
    }

    /// The same verifier with another box scale.
    ///
    /// # Errors
    /// [`Error::Malformed`] for a box scale outside [0.5, 2].
    pub fn with_box_scale(self, box_scale: f32) -> Result<Self> {
        Self::new(self.bins, self.weights, self.bias, self.platt, box_scale)
    }

    /// Orientation bins of the histograms it reads.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// The template.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// The SVM bias.
    pub fn bias(&self) -> f32 {
        self.bias
    }

    /// Platt's `(a, b)`.
    pub fn platt(&self) -> (f32, f32) {
        self.platt
    }

    /// Person height over window body height when the cascades find a person.
    pub fn box_scale(&self) -> f32 {
        self.box_scale
    }

    /// The template's margin on the window at `(x, y)` of `hist`; `buf` holds one block
    /// ([`Verifier::block_len`]).
    ///
    /// # Errors
    /// [`Error::BlockOutside`] for a window outside `hist`, [`Error::OutputLength`] for a wrong
    /// `buf` or a histogram of another bin count.
    pub fn margin(&self, hist: &IntegralHistogram, (x, y): (usize, usize), buf: &mut [f32]) -> Result<f32> {
        let shape = block_shape();
        let n = Self::block_len(self.bins);
        let mut sum = self.bias;
        for (i, w) in self.weights.chunks_exact(n).enumerate() {
            let (bx, by) = (i % BLOCKS_X, i / BLOCKS_X);
            sum += hist.block_dot(x + bx * BLOCK_STRIDE_PX, y + by * BLOCK_STRIDE_PX, &shape, w, buf)?;
        }
        Ok(sum)
    }

    /// The probability that a window with margin `m` is a person.
    pub fn probability(&self, m: f32) -> f32 {
        1.0 / (1.0 + (-(self.platt.0 * m + self.platt.1)).exp())
    }

    /// The descriptor the template is dotted with: every block of the window at `(x, y)`,
    /// L2-Hys normalised, into `out` ([`Verifier::dims`] long).
    ///
    /// # Errors
    /// As [`IntegralHistogram::block`].
    pub fn features(hist: &IntegralHistogram, (x, y): (usize, usize), out: &mut [f32]) -> Result<()> {
        let shape = block_shape();
        let bins = hist.binning().bins();
        let n = Self::block_len(bins);
        if out.len() != Self::dims(bins) {
            return Err(Error::OutputLength {
                what: "verifier features",
                expected: Self::dims(bins),
                actual: out.len(),
            });
        }
        for (i, o) in out.chunks_exact_mut(n).enumerate() {
            let (bx, by) = (i % BLOCKS_X, i / BLOCKS_X);
            hist.block(x + bx * BLOCK_STRIDE_PX, y + by * BLOCK_STRIDE_PX, &shape, o)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradient::{Binning, BinningOptions};
    use crate::image::GrayImage;
    use crate::rng::Rng;

    fn hist(seed: u64) -> IntegralHistogram {
        let mut rng = Rng::new(seed);
        let data: Vec<u8> = (0..120 * 200).map(|_| (rng.next_u32() % 256) as u8).collect();
        let img = GrayImage::from_vec(120, 200, data).unwrap();
        let mut h =
            IntegralHistogram::with_grid(Binning::from_options(&BinningOptions::default()).unwrap(), 4).unwrap();
        h.compute(&img);
        h
    }

    #[test]
    fn the_margin_is_the_template_dotted_with_the_features_plus_the_bias() {
        let h = hist(3);
        let bins = h.binning().bins();
        let mut rng = Rng::new(9);
        let w: Vec<f32> = (0..Verifier::dims(bins)).map(|_| rng.next_u32() as f32 / u32::MAX as f32 - 0.5).collect();
        let v = Verifier::new(bins, w.clone(), 0.25, (2.0, -1.0), 1.1).unwrap();
        let mut f = vec![0.0; Verifier::dims(bins)];
        Verifier::features(&h, (8, 20), &mut f).unwrap();
        let want: f32 = w.iter().zip(&f).map(|(a, b)| a * b).sum::<f32>() + 0.25;
        let got = v.margin(&h, (8, 20), &mut vec![0.0; Verifier::block_len(bins)]).unwrap();
        assert!((got - want).abs() < 1e-3 * want.abs().max(1.0), "{got} vs {want}");
        assert!(v.probability(10.0) > 0.99 && v.probability(-10.0) < 0.01);
        assert!((v.probability(0.5) - 0.5).abs() < 1e-6);
    }

    #[test]
    fn bad_parts_and_windows_are_errors() {
        let bins = 9;
        let ok = || vec![0.0; Verifier::dims(bins)];
        assert!(Verifier::new(bins, vec![0.0; 3], 0.0, (1.0, 0.0), 1.0).is_err());
        let mut nan = ok();
        nan[7] = f32::NAN;
        assert!(Verifier::new(bins, nan, 0.0, (1.0, 0.0), 1.0).is_err());
        assert!(Verifier::new(bins, ok(), 0.0, (0.0, 0.0), 1.0).is_err());
        assert!(Verifier::new(bins, ok(), 0.0, (1.0, f32::INFINITY), 1.0).is_err());
        assert!(Verifier::new(bins, ok(), 0.0, (1.0, 0.0), 3.0).is_err());
        assert!(Verifier::new(0, vec![], 0.0, (1.0, 0.0), 1.0).is_err());
        let v = Verifier::new(bins, ok(), 0.0, (1.0, 0.0), 1.0).unwrap();
        // Another box scale keeps the template, and is checked like the first.
        let grown = v.clone().with_box_scale(1.25).unwrap();
        assert_eq!((grown.box_scale(), grown.weights(), grown.platt()), (1.25, v.weights(), v.platt()));
        assert!(v.clone().with_box_scale(3.0).is_err());
        let h = hist(1);
        let mut buf = vec![0.0; Verifier::block_len(bins)];
        assert!(v.margin(&h, (0, 0), &mut buf).is_ok());
        assert!(matches!(v.margin(&h, (28, 0), &mut buf), Err(Error::BlockOutside { .. })));
        assert!(Verifier::features(&h, (0, 0), &mut [0.0; 5]).is_err());
    }
}
