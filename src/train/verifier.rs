//! Training the window verifier ([`crate::verify`]): a linear SVM on the dense HOG descriptor of
//! person crops against background windows and the cascades' own false detections, Platt's
//! scaling fitted on a third of the windows the SVM did not see, and the box scale measured on
//! photos with people.
//!
//! [`train`] takes the descriptors; the command line (`cascade-pose train verifier`) gathers them
//! (crops from the training set, mining passes with [`crate::train::hard_negatives`]) and prints
//! the learning curve.

use crate::detect::{iou, Detection};
use crate::error::{Error, Result};
use crate::hog::IntegralHistogram;
use crate::image::GrayImage;
use crate::train::rejectors::LabelledCrops;
use crate::train::rng::Rng;
use crate::train::svm::{self, SvmOptions};
use crate::verify::Verifier;
use crate::window::{BODY_BOTTOM_Y, BODY_CENTRE_X, BODY_TOP_Y, WINDOW_HEIGHT_PX, WINDOW_WIDTH_PX};

/// Descriptors of labelled windows, [`Verifier::dims`] values each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Windows {
    /// Row-major descriptors.
    pub features: Vec<f32>,
    /// Person (true) or not, per window.
    pub labels: Vec<bool>,
}

impl Windows {
    /// Windows held.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Adds the descriptors of every crop of `crops` (96x160 gray), labelled `person`, read from
    /// histograms like `template`, on `threads` threads.
    ///
    /// # Errors
    /// A crop of the wrong size.
    pub fn push_crops(
        &mut self,
        crops: &LabelledCrops,
        person: bool,
        template: &IntegralHistogram,
        threads: usize,
    ) -> Result<()> {
        let dims = Verifier::dims(template.binning().bins());
        let n = crops.len();
        let start = self.features.len();
        self.features.resize(start + n * dims, 0.0);
        let chunk = n.div_ceil(threads.max(1)).max(1);
        let out = &mut self.features[start..];
        std::thread::scope(|s| -> Result<()> {
            let handles: Vec<_> = out
                .chunks_mut(chunk * dims)
                .enumerate()
                .map(|(t, part)| {
                    s.spawn(move || -> Result<()> {
                        let mut h = template.clone();
                        for (k, o) in part.chunks_exact_mut(dims).enumerate() {
                            let img = GrayImage::from_vec(
                                WINDOW_WIDTH_PX,
                                WINDOW_HEIGHT_PX,
                                crops.crop(t * chunk + k).to_vec(),
                            )?;
                            h.compute(&img);
                            Verifier::features(&h, (0, 0), o)?;
                        }
                        Ok(())
                    })
                })
                .collect();
            for h in handles {
                h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))?;
            }
            Ok(())
        })?;
        self.labels.extend(std::iter::repeat_n(person, n));
        Ok(())
    }
}

/// Writes into `out` the 96x160 crop `crop` scaled by `scale` about the window's body centre and
/// moved by `(dx, dy)` pixels (bilinear, edges replicated): a person as the pyramid's scale steps
/// and the scan's stride present them, slightly off the training alignment.
pub fn jittered(crop: &[u8], scale: f32, (dx, dy): (f32, f32), out: &mut [u8]) {
    let (w, h) = (WINDOW_WIDTH_PX, WINDOW_HEIGHT_PX);
    let (cx, cy) = (BODY_CENTRE_X, (BODY_TOP_Y + BODY_BOTTOM_Y) / 2.0);
    let at = |x: isize, y: isize| {
        f32::from(crop[y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize])
    };
    for (i, o) in out.iter_mut().enumerate().take(w * h) {
        let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
        let u = cx + (x - cx - dx) / scale - 0.5;
        let v = cy + (y - cy - dy) / scale - 0.5;
        let (x0, y0) = (u.floor(), v.floor());
        let (fx, fy) = (u - x0, v - y0);
        let (x0, y0) = (x0 as isize, y0 as isize);
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        *o = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8;
    }
}

/// `count` jittered copies of every crop of `crops` ([`jittered`]): scales log-uniform in
/// [1/1.1, 1.1] (half a pyramid step of 1.2 either way) and moves uniform in ±4 px, drawn from
/// `seed`.
pub fn jitter_crops(crops: &LabelledCrops, count: usize, seed: u64) -> LabelledCrops {
    let mut rng = Rng::new(seed);
    let mut out = LabelledCrops::default();
    let mut px = vec![0u8; WINDOW_WIDTH_PX * WINDOW_HEIGHT_PX];
    for i in 0..crops.len() {
        for _ in 0..count {
            let scale = rng.range(-(1.1f32.ln()), 1.1f32.ln()).exp();
            let shift = (rng.range(-4.0, 4.0), rng.range(-4.0, 4.0));
            jittered(crops.crop(i), scale, shift, &mut px);
            out.push(&px, 0);
        }
    }
    out
}

/// Options of [`train`].
#[derive(Debug, Clone, PartialEq)]
pub struct VerifierOptions {
    /// The SVM's C (with the classes weighted to equal total weight).
    pub c: f32,
    /// Seeds the split into the SVM's two thirds and the calibration third, and the solver.
    pub seed: u64,
}

impl Default for VerifierOptions {
    /// C = 0.1: on held-out TUD, AP@0.5 0.76 against 0.72 with Dalal and Triggs' 0.01 (4 mining
    /// passes each), a weak preference: six runs of nearly this recipe spread over 0.69-0.76
    /// (`models/README.md`).
    fn default() -> Self {
        Self { c: 0.1, seed: 1 }
    }
}

/// What [`train`] measured on the calibration third.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerifierReport {
    /// Windows the SVM was trained on, and held out for calibration.
    pub trained: usize,
    /// Windows held out.
    pub held_out: usize,
    /// Held-out people with a positive margin.
    pub true_positive_rate: f32,
    /// Held-out non-people with a positive margin.
    pub false_positive_rate: f32,
    /// Solver iterations, and whether it converged.
    pub iterations: usize,
    /// Whether the solver converged.
    pub converged: bool,
}

/// Trains the template on two thirds of `windows` and fits Platt's scaling on the other third;
/// the box scale is 1 (see [`box_scale`]).
///
/// # Errors
/// [`Error::InvalidOption`] for fewer than 3 people or 3 non-people, and the errors of the SVM.
pub fn train(windows: &Windows, bins: usize, options: &VerifierOptions) -> Result<(Verifier, VerifierReport)> {
    let dims = Verifier::dims(bins);
    let pos = windows.labels.iter().filter(|&&l| l).count();
    if pos < 3 || windows.len() - pos < 3 || windows.features.len() != windows.len() * dims {
        return Err(Error::InvalidOption {
            name: "windows",
            value: format!("{pos} people, {} others", windows.len() - pos),
            expected: "at least 3 of each, with descriptors of the verifier's length",
        });
    }
    let mut rng = Rng::new(options.seed);
    let mut order: Vec<usize> = (0..windows.len()).collect();
    // Fisher-Yates.
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i as u32 + 1) as usize);
    }
    let (fit, calibrate) = order.split_at(windows.len() * 2 / 3);
    let mut features = Vec::with_capacity(fit.len() * dims);
    let mut labels = Vec::with_capacity(fit.len());
    for &i in fit {
        features.extend_from_slice(&windows.features[i * dims..(i + 1) * dims]);
        labels.push(windows.labels[i]);
    }
    let fit_pos = labels.iter().filter(|&&l| l).count().max(1);
    let fit_neg = (labels.len() - fit_pos).max(1);
    let svm_options = SvmOptions {
        c: options.c,
        positive_weight: labels.len() as f32 / (2.0 * fit_pos as f32),
        negative_weight: labels.len() as f32 / (2.0 * fit_neg as f32),
        ..SvmOptions::default()
    };
    let (svm, report) = svm::train(&features, dims, &labels, &svm_options, &mut rng)?;
    let margins: Vec<f32> =
        calibrate.iter().map(|&i| svm.decision(&windows.features[i * dims..(i + 1) * dims])).collect();
    let truth: Vec<bool> = calibrate.iter().map(|&i| windows.labels[i]).collect();
    let (a, b) = platt(&margins, &truth);
    let rate = |want: bool| {
        let n = truth.iter().filter(|&&t| t == want).count().max(1);
        margins.iter().zip(&truth).filter(|(m, &t)| t == want && **m > 0.0).count() as f32 / n as f32
    };
    let verifier = Verifier::new(bins, svm.weights, svm.bias, (a, b), 1.0)?;
    Ok((
        verifier,
        VerifierReport {
            trained: fit.len(),
            held_out: calibrate.len(),
            true_positive_rate: rate(true),
            false_positive_rate: rate(false),
            iterations: report.iterations,
            converged: report.converged,
        },
    ))
}

/// Platt's sigmoid `p = 1 / (1 + exp(-(a m + b)))` fitted to `margins` and `labels` by Newton's
/// method on the regularised targets of Platt (1999); `a` is kept positive.
pub fn platt(margins: &[f32], labels: &[bool]) -> (f32, f32) {
    let pos = labels.iter().filter(|&&l| l).count() as f64;
    let neg = labels.len() as f64 - pos;
    let (hi, lo) = ((pos + 1.0) / (pos + 2.0), 1.0 / (neg + 2.0));
    let (mut a, mut b) = (1.0f64, 0.0f64);
    for _ in 0..100 {
        // Gradient and Hessian of the cross-entropy in (a, b).
        let (mut ga, mut gb, mut haa, mut hab, mut hbb) = (0.0, 0.0, 1e-9, 0.0, 1e-9);
        for (&m, &l) in margins.iter().zip(labels) {
            let m = f64::from(m);
            let t = if l { hi } else { lo };
            let p = 1.0 / (1.0 + (-(a * m + b)).exp());
            let d = p - t;
            ga += d * m;
            gb += d;
            let w = p * (1.0 - p);
            haa += w * m * m;
            hab += w * m;
            hbb += w;
        }
        let det = haa * hbb - hab * hab;
        if det.abs() < 1e-18 {
            break;
        }
        let (da, db) = ((hbb * ga - hab * gb) / det, (haa * gb - hab * ga) / det);
        a -= da;
        b -= db;
        if da.abs() < 1e-9 && db.abs() < 1e-9 {
            break;
        }
    }
    if !(a.is_finite() && b.is_finite()) || a <= 0.0 {
        return (1.0, 0.0);
    }
    (a as f32, b as f32)
}

/// Person height over detected box height, the median over the people of `photos` found (the
/// strongest detection at IoU ≥ 0.3 with each), or `None` if none was found; `found[i]` are the
/// detections made with a box scale of 1 on the photo whose people are `people[i]`.
pub fn box_scale(found: &[Vec<Detection>], people: &[Vec<[f32; 4]>]) -> Option<f32> {
    let mut ratios: Vec<f32> = Vec::new();
    for (dets, boxes) in found.iter().zip(people) {
        for p in boxes {
            let best = dets.iter().filter(|d| iou(&d.bbox, p) >= 0.3).max_by(|a, b| a.score.total_cmp(&b.score));
            if let Some(d) = best {
                ratios.push((p[3] - p[1]) / (d.bbox[3] - d.bbox[1]).max(1.0));
            }
        }
    }
    if ratios.is_empty() {
        return None;
    }
    ratios.sort_by(f32::total_cmp);
    Some(ratios[ratios.len() / 2].clamp(0.5, 2.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradient::{Binning, BinningOptions};
    use crate::train::dataset::CROP_BYTES;

    /// A crop with a bright upright bar (a "person") or a horizontal one.
    fn crop(person: bool, k: usize) -> Vec<u8> {
        let mut c = vec![40u8; CROP_BYTES];
        for y in 0..WINDOW_HEIGHT_PX {
            for x in 0..WINDOW_WIDTH_PX {
                let on = if person {
                    (40..56).contains(&x) && (32..128).contains(&y)
                } else {
                    (10..86).contains(&x) && (70 + k % 20..86 + k % 20).contains(&y)
                };
                let noise = ((x * 31 + y * 17 + k * 7) % 23) as u8;
                c[y * WINDOW_WIDTH_PX + x] = if on { 200 } else { 40 } + noise;
            }
        }
        c
    }

    #[test]
    fn a_template_learns_upright_bars_from_horizontal_ones_and_is_calibrated() {
        let template =
            IntegralHistogram::with_grid(Binning::from_options(&BinningOptions::default()).unwrap(), 4).unwrap();
        let (mut people, mut others) = (LabelledCrops::default(), LabelledCrops::default());
        for k in 0..30 {
            people.push(&crop(true, k), 0);
            others.push(&crop(false, k), 0);
        }
        let mut w = Windows::default();
        w.push_crops(&people, true, &template, 2).unwrap();
        w.push_crops(&others, false, &template, 1).unwrap();
        assert_eq!(w.len(), 60);
        let (v, report) = train(&w, 9, &VerifierOptions { c: 1.0, seed: 3 }).unwrap();
        assert_eq!(report.true_positive_rate, 1.0);
        assert_eq!(report.false_positive_rate, 0.0);
        let mut h = template.clone();
        h.compute(&GrayImage::from_vec(96, 160, crop(true, 99)).unwrap());
        let m = v.margin(&h, (0, 0), &mut vec![0.0; Verifier::block_len(9)]).unwrap();
        assert!(v.probability(m) > 0.5, "margin {m}");
        // Threads do not change the descriptors.
        let mut one = Windows::default();
        one.push_crops(&people, true, &template, 1).unwrap();
        assert_eq!(one.features, w.features[..one.features.len()]);
    }

    #[test]
    fn jitter_is_the_identity_at_scale_1_and_moves_and_grows_the_body() {
        let c = crop(true, 0);
        let mut out = vec![0u8; CROP_BYTES];
        jittered(&c, 1.0, (0.0, 0.0), &mut out);
        assert_eq!(out, c);
        // Moved 4 px right: column 44 now holds what column 40 held.
        jittered(&c, 1.0, (4.0, 0.0), &mut out);
        assert_eq!(out[50 * 96 + 44], c[50 * 96 + 40]);
        assert_eq!(out[50 * 96 + 40], c[50 * 96 + 36]);
        // Twice the size about (48, 80): the bar's top edge (y = 32) goes to y = 80 - 2 * 48 < 0,
        // and its left edge (x = 40) to x = 48 - 2 * 8 = 32.
        jittered(&c, 2.0, (0.0, 0.0), &mut out);
        assert!(out[5 * 96 + 40] > 150 && out[80 * 96 + 30] < 100 && out[80 * 96 + 34] > 150);
        let many = jitter_crops(
            &{
                let mut l = LabelledCrops::default();
                l.push(&c, 0);
                l
            },
            3,
            1,
        );
        assert_eq!(many.len(), 3);
        assert_ne!(many.crop(0), many.crop(1));
    }

    #[test]
    fn platt_scaling_orders_probabilities_like_margins() {
        let margins: Vec<f32> = (0..40).map(|i| i as f32 / 10.0 - 2.0).collect();
        let labels: Vec<bool> = margins.iter().enumerate().map(|(i, &m)| m > 0.0 || i % 7 == 0).collect();
        let (a, b) = platt(&margins, &labels);
        assert!(a > 0.0 && a.is_finite() && b.is_finite(), "{a} {b}");
        assert_eq!(platt(&[], &[]), (1.0, 0.0));
        let p = |m: f32| 1.0 / (1.0 + (-(a * m + b)).exp());
        assert!(p(-2.0) < 0.3 && p(2.0) > 0.9 && p(-1.0) < p(1.0));
    }

    #[test]
    fn the_box_scale_is_the_median_height_ratio_of_matched_people() {
        let det = |b: [f32; 4], score: f32| Detection {
            bbox: b,
            score,
            class: 0,
            theta_rad: 0.0,
            mu: 0.0,
            joints: [[0.0; 2]; crate::skeleton::JOINT_COUNT],
            joint_confidence: [0.0; crate::skeleton::JOINT_COUNT],
            joints_3d: [[0.0; 3]; crate::skeleton::JOINT_COUNT],
            window: (0, 0, 0),
        };
        let found = vec![vec![det([0.0, 10.0, 40.0, 90.0], 0.9), det([200.0, 0.0, 240.0, 80.0], 0.5)], vec![]];
        let people = vec![vec![[0.0, 0.0, 50.0, 100.0]], vec![[0.0, 0.0, 10.0, 10.0]]];
        assert_eq!(box_scale(&found, &people), Some(100.0 / 80.0));
        assert_eq!(box_scale(&[vec![]], &people[..1]), None);
    }
}
