//! The scale pyramid: the frame at successively smaller sizes, so a fixed-size detection window sees
//! people of every height (thesis sect. 7.2). Level 0 is the frame shrunk by `first_scale` (the frame
//! itself at 1, enlarged below 1, so that people smaller than the window are found); level i is
//! level i-1 shrunk by `scale_step`, down to the smallest size that still holds the window.

use crate::error::{Error, Result};
use crate::image::{GrayImage, Resampler};

/// Options for [`PyramidSpec::from_options`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PyramidOptions {
    /// Size ratio between consecutive levels, in (1, 2]. 1.2 by default; Dalal & Triggs used 1.05,
    /// which costs about 4x more levels.
    pub scale_step: f32,
    /// Levels narrower than this are not built (the detection window's width).
    pub min_width_px: usize,
    /// Levels shorter than this are not built (the detection window's height).
    pub min_height_px: usize,
    /// The most levels built, whatever the frame size.
    pub max_levels: usize,
    /// Frame pixels per pixel of level 0, in [1/3, 2]: below 1 level 0 is the frame enlarged.
    pub first_scale: f32,
}

impl Default for PyramidOptions {
    fn default() -> Self {
        // 96x160 is the aligned training window of the CVPR 2008 paper behind ch. 6-7.
        Self { scale_step: 1.2, min_width_px: 96, min_height_px: 160, max_levels: 32, first_scale: 1.0 }
    }
}

/// Validated pyramid parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PyramidSpec {
    scale_step: f32,
    min_width_px: usize,
    min_height_px: usize,
    max_levels: usize,
    first_scale: f32,
}

/// The largest `max_levels` accepted: 1.05^64 is already a 22x size range.
pub const MAX_PYRAMID_LEVELS: usize = 64;

impl PyramidSpec {
    /// Validates `options`.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] naming the first bad field.
    pub fn from_options(options: &PyramidOptions) -> Result<Self> {
        let step = options.scale_step;
        if !(step > 1.0 && step <= 2.0) {
            return Err(Error::InvalidOption {
                name: "scale_step",
                value: step.to_string(),
                expected: "a ratio above 1 and at most 2 (larger steps alias with bilinear resampling)",
            });
        }
        if options.min_width_px == 0 || options.min_width_px > crate::image::MAX_FRAME_SIDE_PX {
            return Err(Error::InvalidOption {
                name: "min_width_px",
                value: options.min_width_px.to_string(),
                expected: "1..=8192",
            });
        }
        if options.min_height_px == 0 || options.min_height_px > crate::image::MAX_FRAME_SIDE_PX {
            return Err(Error::InvalidOption {
                name: "min_height_px",
                value: options.min_height_px.to_string(),
                expected: "1..=8192",
            });
        }
        if options.max_levels == 0 || options.max_levels > MAX_PYRAMID_LEVELS {
            return Err(Error::InvalidOption {
                name: "max_levels",
                value: options.max_levels.to_string(),
                expected: "1..=64",
            });
        }
        // Bilinear resampling aliases beyond a factor of 2; below 1/3 the enlarged frame is mostly
        // interpolation and 9 times the work.
        if !(options.first_scale >= 1.0 / 3.0 - 1e-6 && options.first_scale <= 2.0) {
            return Err(Error::InvalidOption {
                name: "first_scale",
                value: options.first_scale.to_string(),
                expected: "frame pixels per level-0 pixel in [1/3, 2]",
            });
        }
        Ok(Self {
            scale_step: step,
            min_width_px: options.min_width_px,
            min_height_px: options.min_height_px,
            max_levels: options.max_levels,
            first_scale: options.first_scale,
        })
    }

    /// The ratio between consecutive levels.
    pub fn scale_step(&self) -> f32 {
        self.scale_step
    }

    /// The sizes of the levels for a `width` x `height` frame, level 0 first, written into `out`
    /// (cleared first). Level i has sides `round(side / step^i)`; the list stops before the first level
    /// smaller than the minimum size or after `max_levels`. Empty if the frame itself is too small.
    pub fn level_sizes(&self, width: usize, height: usize, out: &mut Vec<(usize, usize)>) {
        out.clear();
        let mut scale = f64::from(self.first_scale);
        while out.len() < self.max_levels {
            let w = (width as f64 / scale).round() as usize;
            let h = (height as f64 / scale).round() as usize;
            if w < self.min_width_px || h < self.min_height_px {
                break;
            }
            out.push((w, h));
            scale *= f64::from(self.scale_step);
        }
    }
}

/// A scale pyramid whose level buffers are reused from frame to frame.
#[derive(Debug, Clone)]
pub struct Pyramid {
    spec: PyramidSpec,
    levels: Vec<GrayImage>,
    sizes: Vec<(usize, usize)>,
    len: usize,
    resampler: Resampler,
}

impl Pyramid {
    /// An empty pyramid for `spec`.
    pub fn new(spec: PyramidSpec) -> Self {
        Self {
            spec,
            levels: Vec::new(),
            sizes: Vec::with_capacity(spec.max_levels),
            len: 0,
            resampler: Resampler::default(),
        }
    }

    /// Rebuilds the levels from `base`: level 0 is a copy of `base`, each further level is resampled from
    /// the one before it.
    ///
    /// # Allocations
    /// Only when the frame is larger than any before it (or the first time).
    pub fn build(&mut self, base: &GrayImage) {
        self.spec.level_sizes(base.width(), base.height(), &mut self.sizes);
        self.len = self.sizes.len();
        while self.levels.len() < self.len {
            self.levels.push(GrayImage::default());
        }
        for i in 0..self.len {
            let (w, h) = self.sizes[i];
            let (done, rest) = self.levels.split_at_mut(i);
            let level = &mut rest[0];
            // Sizes come from a validated frame, so they are usable; resize cannot fail.
            if level.resize(w, h).is_err() {
                self.len = i;
                return;
            }
            match done.last() {
                None if (w, h) == (base.width(), base.height()) => level.data_mut().copy_from_slice(base.data()),
                None => level.resample_from_with(base, &mut self.resampler),
                Some(prev) => level.resample_from_with(prev, &mut self.resampler),
            }
        }
    }

    /// The levels built by the last [`Pyramid::build`], largest first.
    pub fn levels(&self) -> &[GrayImage] {
        &self.levels[..self.len]
    }

    /// How many base-frame pixels one pixel of level `i` spans, along x and y (about step^i; the exact
    /// ratio of the rounded sizes). `None` past the last level.
    pub fn scale(&self, i: usize, base_width: usize, base_height: usize) -> Option<(f32, f32)> {
        let (w, h) = *self.sizes.get(i).filter(|_| i < self.len)?;
        Some((base_width as f32 / w as f32, base_height as f32 / h as f32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    #[test]
    fn rejects_bad_options() {
        let bad = [
            PyramidOptions { scale_step: 1.0, ..Default::default() },
            PyramidOptions { scale_step: f32::NAN, ..Default::default() },
            PyramidOptions { scale_step: 2.5, ..Default::default() },
            PyramidOptions { min_width_px: 0, ..Default::default() },
            PyramidOptions { max_levels: 0, ..Default::default() },
            PyramidOptions { max_levels: 65, ..Default::default() },
            PyramidOptions { first_scale: 0.3, ..Default::default() },
            PyramidOptions { first_scale: 2.5, ..Default::default() },
            PyramidOptions { first_scale: f32::NAN, ..Default::default() },
        ];
        for options in bad {
            assert!(matches!(PyramidSpec::from_options(&options), Err(Error::InvalidOption { .. })), "{options:?}");
        }
    }

    #[test]
    fn a_first_scale_below_one_enlarges_level_zero() {
        let spec = PyramidSpec::from_options(&PyramidOptions {
            scale_step: 2.0,
            min_width_px: 10,
            min_height_px: 10,
            max_levels: 32,
            first_scale: 0.5,
        })
        .unwrap();
        let mut sizes = Vec::new();
        spec.level_sizes(40, 20, &mut sizes);
        assert_eq!(sizes, vec![(80, 40), (40, 20), (20, 10)]);
        let mut p = Pyramid::new(spec);
        let ramp: Vec<u8> = (0..800).map(|i| (i % 40 * 5) as u8).collect();
        p.build(&GrayImage::from_vec(40, 20, ramp).unwrap());
        assert_eq!(p.levels().len(), 3);
        assert_eq!((p.levels()[0].width(), p.levels()[0].height()), (80, 40));
        // Enlarged 2x: level-0 pixels 2k and 2k+1 straddle frame pixel k.
        assert_eq!(p.scale(0, 40, 20), Some((0.5, 0.5)));
        let row = p.levels()[0].row(10);
        assert!(row[41] > row[39] && row[79] >= row[78], "{row:?}");
    }

    #[test]
    fn levels_shrink_by_the_step_until_the_window_no_longer_fits() {
        let spec = PyramidSpec::from_options(&PyramidOptions {
            scale_step: 2.0,
            min_width_px: 10,
            min_height_px: 10,
            max_levels: 32,
            first_scale: 1.0,
        })
        .unwrap();
        let mut sizes = Vec::new();
        spec.level_sizes(100, 80, &mut sizes);
        assert_eq!(sizes, vec![(100, 80), (50, 40), (25, 20), (13, 10)]);
        spec.level_sizes(9, 80, &mut sizes);
        assert!(sizes.is_empty());
    }

    #[test]
    fn pyramid_of_a_constant_image_is_constant() {
        let spec = PyramidSpec::from_options(&PyramidOptions {
            scale_step: 1.2,
            min_width_px: 8,
            min_height_px: 8,
            max_levels: 32,
            first_scale: 1.0,
        })
        .unwrap();
        let mut pyramid = Pyramid::new(spec);
        pyramid.build(&GrayImage::from_vec(64, 48, vec![200; 64 * 48]).unwrap());
        assert!(pyramid.levels().len() > 3);
        for level in pyramid.levels() {
            assert!(level.data().iter().all(|&v| v == 200));
        }
        let (sx, sy) = pyramid.scale(1, 64, 48).unwrap();
        assert!((sx - 1.2).abs() < 0.05 && (sy - 1.2).abs() < 0.05);
        assert!(pyramid.scale(99, 64, 48).is_none());
        // A smaller frame afterwards reuses the buffers and gives fewer levels.
        let before = pyramid.levels().len();
        pyramid.build(&GrayImage::from_vec(16, 16, vec![1; 256]).unwrap());
        assert!(pyramid.levels().len() < before);
    }
}
