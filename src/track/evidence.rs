//! The image evidence the particle filter's likelihood reads (thesis sect. 5.3.3): an edge map
//! turned into a distance transform, for chamfer matching of the projected landmarks, and a
//! foreground mask from adaptive background subtraction.
//!
//! - **Edges**: central-difference gradient magnitude of the gray frame above
//!   [`EvidenceOptions::edge_threshold`] (on the 0-255 scale, |∇I| = √(gx² + gy²) / 2).
//! - **Distance transform**: the two-pass 3-4 chamfer (Borgefors 1986) to the nearest edge pixel, in
//!   pixels (the 3-4 weights divided by 3: within 8 % of Euclidean).
//! - **Background**: one running Gaussian per pixel (mean and variance, the single-mode case of
//!   Stauffer and Grimson). A pixel is foreground when it is more than `k` standard deviations
//!   from the mean (the deviation floored at `min_sd`); background pixels update the model at rate
//!   `rate`, foreground ones at a tenth of it, so a person who stops fades into the background only
//!   slowly. The first frame initialises the model.
//!
//! Buffers are kept between frames: nothing is allocated once the frame size is known.

use crate::error::{Error, Result};
use crate::image::GrayImage;

/// Settings of [`Evidence`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvidenceOptions {
    /// Gradient magnitude (0-255 scale) above which a pixel is an edge.
    pub edge_threshold: f32,
    /// Foreground beyond this many standard deviations.
    pub k: f32,
    /// The smallest standard deviation of a pixel's background, gray levels.
    pub min_sd: f32,
    /// Background learning rate per frame.
    pub rate: f32,
}

impl Default for EvidenceOptions {
    fn default() -> Self {
        Self { edge_threshold: 20.0, k: 3.0, min_sd: 6.0, rate: 0.02 }
    }
}

impl EvidenceOptions {
    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for values that are not finite and positive, or a rate above 1.
    pub fn validate(&self) -> Result<()> {
        let ok = [self.edge_threshold, self.k, self.min_sd, self.rate].iter().all(|v| v.is_finite() && *v > 0.0)
            && self.rate <= 1.0;
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidOption {
                name: "evidence options",
                value: format!("{self:?}"),
                expected: "positive, finite values and a rate of at most 1",
            })
        }
    }
}

/// The evidence of the last frame, and the background model.
#[derive(Debug, Clone)]
pub struct Evidence {
    options: EvidenceOptions,
    width: usize,
    height: usize,
    /// Whether a frame has set up the background model.
    initialised: bool,
    mean: Vec<f32>,
    var: Vec<f32>,
    foreground: Vec<u8>,
    distance: Vec<f32>,
    /// Chamfer distances in thirds of a pixel, for the two passes.
    scratch: Vec<u32>,
}

const FAR: u32 = u32::MAX / 4;

impl Evidence {
    /// Evidence with `options`, sized on the first frame.
    ///
    /// # Errors
    /// As [`EvidenceOptions::validate`].
    pub fn new(options: EvidenceOptions) -> Result<Self> {
        options.validate()?;
        Ok(Self {
            options,
            width: 0,
            height: 0,
            initialised: false,
            mean: Vec::new(),
            var: Vec::new(),
            foreground: Vec::new(),
            distance: Vec::new(),
            scratch: Vec::new(),
        })
    }

    /// Forgets the background (the next frame starts a new model).
    pub fn reset(&mut self) {
        self.initialised = false;
    }

    /// Frame width of the last update.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height of the last update.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Whether the pixel is foreground (false outside the frame or before any frame).
    pub fn is_foreground(&self, x: f32, y: f32) -> bool {
        if !(x >= 0.0 && y >= 0.0) {
            return false;
        }
        let (xi, yi) = (x as usize, y as usize);
        xi < self.width && yi < self.height && self.foreground[yi * self.width + xi] != 0
    }

    /// Distance to the nearest edge in pixels at (x, y), or `None` outside the frame.
    pub fn edge_distance(&self, x: f32, y: f32) -> Option<f32> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (xi, yi) = (x as usize, y as usize);
        (xi < self.width && yi < self.height).then(|| self.distance[yi * self.width + xi])
    }

    /// The foreground mask (1 = foreground), row-major.
    pub fn foreground(&self) -> &[u8] {
        &self.foreground
    }

    /// The edge distance transform, row-major.
    pub fn distances(&self) -> &[f32] {
        &self.distance
    }

    /// Reads `frame`: foreground against the model (then updates it), edges and their distance
    /// transform. A frame of another size restarts the background model.
    pub fn update(&mut self, frame: &GrayImage) {
        let (w, h) = (frame.width(), frame.height());
        if w != self.width || h != self.height || self.mean.len() != w * h {
            self.width = w;
            self.height = h;
            self.mean.resize(w * h, 0.0);
            self.var.resize(w * h, 0.0);
            self.foreground.resize(w * h, 0);
            self.distance.resize(w * h, 0.0);
            self.scratch.resize(w * h, 0);
            self.initialised = false;
        }
        let o = self.options;
        let data = frame.data();
        if !self.initialised {
            for (i, &v) in data.iter().enumerate() {
                self.mean[i] = f32::from(v);
                self.var[i] = o.min_sd * o.min_sd;
                self.foreground[i] = 0;
            }
        } else {
            let floor = o.min_sd * o.min_sd;
            for (i, &v) in data.iter().enumerate() {
                let v = f32::from(v);
                let d = v - self.mean[i];
                let var = self.var[i].max(floor);
                let fg = d * d > o.k * o.k * var;
                self.foreground[i] = u8::from(fg);
                let r = if fg { o.rate * 0.1 } else { o.rate };
                self.mean[i] += r * d;
                self.var[i] += r * (d * d - self.var[i]);
            }
        }
        self.initialised = true;
        // Edges: seeds of the distance transform.
        let t2 = (2.0 * o.edge_threshold).powi(2);
        for y in 0..h {
            for x in 0..w {
                let at = |xx: usize, yy: usize| f32::from(data[yy * w + xx]);
                let edge = x > 0 && y > 0 && x + 1 < w && y + 1 < h && {
                    let gx = at(x + 1, y) - at(x - 1, y);
                    let gy = at(x, y + 1) - at(x, y - 1);
                    gx * gx + gy * gy > t2
                };
                self.scratch[y * w + x] = if edge { 0 } else { FAR };
            }
        }
        chamfer(&mut self.scratch, w, h);
        for (d, &s) in self.distance.iter_mut().zip(&self.scratch) {
            *d = s as f32 / 3.0;
        }
    }
}

/// The two-pass 3-4 chamfer distance transform in place (0 at seeds, FAR elsewhere on entry).
fn chamfer(d: &mut [u32], w: usize, h: usize) {
    for y in 0..h {
        for x in 0..w {
            let mut v = d[y * w + x];
            if x > 0 {
                v = v.min(d[y * w + x - 1] + 3);
            }
            if y > 0 {
                v = v.min(d[(y - 1) * w + x] + 3);
                if x > 0 {
                    v = v.min(d[(y - 1) * w + x - 1] + 4);
                }
                if x + 1 < w {
                    v = v.min(d[(y - 1) * w + x + 1] + 4);
                }
            }
            d[y * w + x] = v;
        }
    }
    for y in (0..h).rev() {
        for x in (0..w).rev() {
            let mut v = d[y * w + x];
            if x + 1 < w {
                v = v.min(d[y * w + x + 1] + 3);
            }
            if y + 1 < h {
                v = v.min(d[(y + 1) * w + x] + 3);
                if x + 1 < w {
                    v = v.min(d[(y + 1) * w + x + 1] + 4);
                }
                if x > 0 {
                    v = v.min(d[(y + 1) * w + x - 1] + 4);
                }
            }
            d[y * w + x] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    fn frame(w: usize, h: usize, f: impl Fn(usize, usize) -> u8) -> GrayImage {
        GrayImage::from_vec(w, h, (0..w * h).map(|i| f(i % w, i / w)).collect()).unwrap()
    }

    #[test]
    fn the_distance_transform_is_near_euclidean_from_a_step_edge() {
        // A vertical step between x = 19 and x = 20.
        let f = frame(40, 30, |x, _| if x < 20 { 40 } else { 200 });
        let mut e = Evidence::new(EvidenceOptions::default()).unwrap();
        e.update(&f);
        for x in [0usize, 5, 10, 30, 39] {
            let d = e.edge_distance(x as f32, 15.0).unwrap();
            let want = (x as f32 - 19.5).abs() - 0.5;
            assert!((d - want).abs() <= 1.0, "x {x}: {d} vs {want}");
        }
        assert!(e.edge_distance(-1.0, 0.0).is_none() && e.edge_distance(40.0, 0.0).is_none());
    }

    #[test]
    fn a_moving_square_is_foreground_and_the_background_is_not() {
        let mut e = Evidence::new(EvidenceOptions::default()).unwrap();
        let bg = |x: usize, y: usize| ((x * 7 + y * 13) % 50) as u8 + 60;
        for t in 0..10usize {
            let f = frame(64, 48, |x, y| {
                let inside = (x as isize - (10 + 3 * t) as isize).abs() < 5 && (20..30).contains(&y);
                if inside && t > 0 {
                    220
                } else {
                    bg(x, y)
                }
            });
            e.update(&f);
        }
        // The square at t = 9 is centred on x = 37.
        assert!(e.is_foreground(37.0, 25.0));
        assert!(!e.is_foreground(5.0, 5.0) && !e.is_foreground(60.0, 40.0));
        let count = e.foreground().iter().filter(|&&v| v != 0).count();
        assert!((80..=100).contains(&count), "{count} foreground pixels for a 9 x 10 square");
    }

    #[test]
    fn bad_options_are_errors() {
        assert!(Evidence::new(EvidenceOptions { rate: 1.5, ..EvidenceOptions::default() }).is_err());
        assert!(Evidence::new(EvidenceOptions { k: f32::NAN, ..EvidenceOptions::default() }).is_err());
    }
}
