//! The thesis's baselines for the pose classifier (sect. 6.5), in the same harness as the
//! cascades: the same training crops and held-out crops, HOG from the same integral histograms,
//! the same metrics ([`crate::train::cascades::score`]), every training time measured in the run.
//!
//! - **Dense HOG grids**: the window cut into `cols x rows` blocks, each of 2 x 2 cells with the
//!   model's orientation bins, L2-Hys per block (the thesis used grids 4x4, 5x5 and 7x12 and the
//!   three together).
//! - **One-vs-all linear SVMs** ([`crate::train::svm`], each class against the rest with balanced
//!   class weights); the class with the highest decision value wins.
//! - **Random forest** ([`crate::train::forest`]), `m ≈ √D`; the trees vote.
//! - **PSH** ([`crate::train::psh`]); the K nearest crops found vote.
//!
//! The 2D pose of every classifier is the vote-weighted mean of the class mean poses, as for the
//! cascades.

use crate::cascade::{mean_pose_2d, ClassInfo};
use crate::error::{Error, Result};
use crate::gradient::Binning;
use crate::hog::{l2_hys, IntegralHistogram};
use crate::rng::Rng;
use crate::train::cascades::{integrals, score, ClassSet, Metrics};
use crate::train::classes::TorusGrid;
use crate::train::forest::{Forest, ForestOptions};
use crate::train::psh::{Psh, PshOptions};
use crate::train::svm::{self, LinearSvm, SvmOptions};
use crate::window::{WINDOW_HEIGHT_PX as H, WINDOW_WIDTH_PX as W};
use std::time::Instant;

/// A dense grid of HOG blocks over the window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DenseGrid {
    /// Blocks across.
    pub cols: usize,
    /// Blocks down.
    pub rows: usize,
}

impl DenseGrid {
    /// The thesis's three grids: 4x4, 5x5 and 7x12.
    pub const THESIS: [DenseGrid; 3] =
        [DenseGrid { cols: 4, rows: 4 }, DenseGrid { cols: 5, rows: 5 }, DenseGrid { cols: 7, rows: 12 }];

    /// Features of the grid with `bins` bins.
    pub fn dims(&self, bins: usize) -> usize {
        self.cols * self.rows * 4 * bins
    }
}

/// The dense HOG features of the window at (0, 0) of `hist` over `grids`, appended to `out`.
///
/// # Errors
/// [`Error::InvalidOption`] for a grid with 0 blocks or blocks of less than 2x2 px, and the
/// errors of [`IntegralHistogram::rect`].
pub fn dense_features(hist: &IntegralHistogram, grids: &[DenseGrid], out: &mut Vec<f32>) -> Result<()> {
    let bins = hist.binning().bins();
    let mut block = vec![0.0f32; 4 * bins];
    for g in grids {
        if g.cols == 0 || g.rows == 0 || W / g.cols < 2 || H / g.rows < 2 {
            return Err(Error::InvalidOption {
                name: "dense grid",
                value: format!("{}x{}", g.cols, g.rows),
                expected: "blocks of at least 2x2 px in the 96x160 window",
            });
        }
        for r in 0..g.rows {
            for c in 0..g.cols {
                let (x0, x1) = (c * W / g.cols, (c + 1) * W / g.cols);
                let (y0, y1) = (r * H / g.rows, (r + 1) * H / g.rows);
                let (xm, ym) = ((x0 + x1) / 2, (y0 + y1) / 2);
                for (k, (a, b, cc, d)) in
                    [(x0, xm, y0, ym), (xm, x1, y0, ym), (x0, xm, ym, y1), (xm, x1, ym, y1)].into_iter().enumerate()
                {
                    hist.rect(a, cc, b, d, &mut block[k * bins..(k + 1) * bins])?;
                }
                l2_hys(&mut block);
                out.extend_from_slice(&block);
            }
        }
    }
    Ok(())
}

/// The dense features of every crop of `set`, row after row, and the row length.
///
/// # Errors
/// As [`dense_features`].
pub fn feature_matrix(set: &ClassSet, binning: &Binning, grids: &[DenseGrid]) -> Result<(Vec<f32>, usize)> {
    let hists = integrals(set, &IntegralHistogram::new(*binning));
    let mut out = Vec::new();
    for h in &hists {
        dense_features(h, grids, &mut out)?;
    }
    let dims = grids.iter().map(|g| g.dims(binning.bins())).sum();
    Ok((out, dims))
}

/// One linear SVM per class against the rest.
#[derive(Debug, Clone, PartialEq)]
pub struct OneVsAll {
    /// The SVM of each class.
    pub svms: Vec<LinearSvm>,
}

impl OneVsAll {
    /// Trains `classes` SVMs on `threads` threads.
    ///
    /// # Errors
    /// The errors of [`svm::train`] (e.g. a class without crops).
    pub fn train(
        features: &[f32],
        dims: usize,
        labels: &[usize],
        classes: usize,
        options: &SvmOptions,
        seed: u64,
        threads: usize,
    ) -> Result<Self> {
        let n = labels.len();
        let chunk = classes.div_ceil(threads.max(1)).max(1);
        let all: Vec<usize> = (0..classes).collect();
        let svms: Vec<Result<LinearSvm>> = std::thread::scope(|s| {
            let handles: Vec<_> = all
                .chunks(chunk)
                .map(|part| {
                    s.spawn(move || {
                        part.iter()
                            .map(|&c| {
                                let y: Vec<bool> = labels.iter().map(|&l| l == c).collect();
                                let pos = y.iter().filter(|&&v| v).count().max(1);
                                let neg = (n - pos).max(1);
                                let o = SvmOptions {
                                    positive_weight: options.positive_weight * n as f32 / (2.0 * pos as f32),
                                    negative_weight: options.negative_weight * n as f32 / (2.0 * neg as f32),
                                    ..options.clone()
                                };
                                svm::train(features, dims, &y, &o, &mut Rng::new(seed ^ c as u64)).map(|(m, _)| m)
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
        });
        Ok(Self { svms: svms.into_iter().collect::<Result<_>>()? })
    }

    /// One vote for the class of the highest decision value.
    pub fn vote(&self, x: &[f32]) -> Vec<u32> {
        let mut votes = vec![0u32; self.svms.len()];
        if let Some((best, _)) =
            self.svms.iter().map(|s| s.decision(x)).enumerate().max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        {
            votes[best] = 1;
        }
        votes
    }
}

/// Options of [`run`].
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineOptions {
    /// The HOG grids of the features.
    pub grids: Vec<DenseGrid>,
    /// The SVMs.
    pub svm: SvmOptions,
    /// The forest.
    pub forest: ForestOptions,
    /// PSH.
    pub psh: PshOptions,
    /// Seed and threads for the SVMs.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
}

impl Default for BaselineOptions {
    /// The thesis's three grids together, `C` = 0.1, 1,000 trees, 200 tables of 18 bits
    /// ([`PshOptions::default`]).
    fn default() -> Self {
        Self {
            grids: DenseGrid::THESIS.to_vec(),
            svm: SvmOptions { c: 0.1, ..SvmOptions::default() },
            forest: ForestOptions::default(),
            psh: PshOptions::default(),
            seed: 1,
            threads: 2,
        }
    }
}

/// What one baseline got.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineResult {
    /// The classifier.
    pub name: String,
    /// Training seconds (features excluded; they are shared).
    pub train_seconds: f32,
    /// Metrics per named evaluation set.
    pub metrics: Vec<(String, Metrics)>,
}

/// Trains and scores the three baselines.
///
/// # Errors
/// The errors of the features and of each trainer.
pub fn run(
    train: &ClassSet,
    tests: &[(&str, &ClassSet)],
    grid: &TorusGrid,
    binning: &Binning,
    classes: &[ClassInfo],
    options: &BaselineOptions,
    progress: &dyn Fn(&str),
) -> Result<Vec<BaselineResult>> {
    let t = Instant::now();
    let (x, dims) = feature_matrix(train, binning, &options.grids)?;
    progress(&format!(
        "dense HOG: {} crops x {dims} features in {:.1} s",
        train.truth.len(),
        t.elapsed().as_secs_f32()
    ));
    let test_x: Vec<(Vec<f32>, usize)> =
        tests.iter().map(|(_, s)| feature_matrix(s, binning, &options.grids)).collect::<Result<_>>()?;
    let labels = &train.crops.classes;
    let n = grid.len();
    let evaluate = |vote: &dyn Fn(&[f32]) -> Vec<u32>| -> Vec<(String, Metrics)> {
        tests
            .iter()
            .zip(&test_x)
            .map(|((name, set), (fx, d))| {
                let m = score(set, grid, |i| {
                    let votes = vote(&fx[i * d..(i + 1) * d]);
                    let pose = mean_pose_2d(classes, &votes);
                    (votes, pose, 0)
                });
                (name.to_string(), m)
            })
            .collect()
    };
    let mut out = Vec::new();

    let t = Instant::now();
    let ova = OneVsAll::train(&x, dims, labels, n, &options.svm, options.seed, options.threads)?;
    let s = t.elapsed().as_secs_f32();
    progress(&format!("one-vs-all SVMs trained in {s:.1} s"));
    out.push(BaselineResult { name: format!("{n} SVMs"), train_seconds: s, metrics: evaluate(&|f| ova.vote(f)) });

    let t = Instant::now();
    let forest = Forest::train(&x, dims, labels, n, &options.forest)?;
    let s = t.elapsed().as_secs_f32();
    progress(&format!("random forest of {} trees trained in {s:.1} s", forest.len()));
    out.push(BaselineResult {
        name: format!("RF {} trees", forest.len()),
        train_seconds: s,
        metrics: evaluate(&|f| {
            let mut v = vec![0u32; n];
            forest.vote(f, forest.len(), &mut v);
            v
        }),
    });

    let t = Instant::now();
    let psh = Psh::train(&x, dims, labels, n, &options.psh)?;
    let s = t.elapsed().as_secs_f32();
    progress(&format!("PSH indexed in {s:.1} s"));
    out.push(BaselineResult {
        name: format!("PSH {}x{} bits", options.psh.tables, options.psh.bits),
        train_seconds: s,
        metrics: evaluate(&|f| psh.vote(f)),
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradient::BinningOptions;
    use crate::train::cascades::{class_infos, tests::set};

    #[test]
    fn dense_grids_have_the_stated_length_and_see_the_structure() {
        let binning = Binning::from_options(&BinningOptions::default()).unwrap();
        let s = set(2, 1);
        let (x, dims) = feature_matrix(&s, &binning, &DenseGrid::THESIS).unwrap();
        assert_eq!(dims, (16 + 25 + 84) * 36);
        assert_eq!(x.len(), 8 * dims);
        assert!(x.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
        // Class 0 and class 2 differ (top vs bottom square), so do their features.
        let d = x[..dims].iter().zip(&x[2 * dims..3 * dims]).map(|(a, b)| (a - b).abs()).sum::<f32>();
        assert!(d > 1.0);
        let h = integrals(&s, &IntegralHistogram::new(binning));
        assert!(dense_features(&h[0], &[DenseGrid { cols: 0, rows: 3 }], &mut Vec::new()).is_err());
        assert!(dense_features(&h[0], &[DenseGrid { cols: 60, rows: 3 }], &mut Vec::new()).is_err());
    }

    #[test]
    fn the_baselines_tell_the_synthetic_classes_apart() {
        let binning = Binning::from_options(&BinningOptions::default()).unwrap();
        let (train, test) = (set(20, 1), set(8, 2));
        let grid = TorusGrid::new(2, 2).unwrap();
        let options = BaselineOptions {
            grids: vec![DenseGrid { cols: 4, rows: 4 }],
            forest: ForestOptions { trees: 20, ..ForestOptions::default() },
            psh: PshOptions {
                tables: 20,
                bits: 8,
                candidates: 500,
                keep: 100,
                pairs: 300,
                neighbours: 5,
                ..PshOptions::default()
            },
            ..BaselineOptions::default()
        };
        let infos = class_infos(&train, &grid);
        let results = run(&train, &[("test", &test)], &grid, &binning, &infos, &options, &|_| {}).unwrap();
        assert_eq!(results.len(), 3);
        for r in &results {
            let m = &r.metrics[0].1;
            assert!(m.exact > 0.9, "{}: {m:?}", r.name);
        }
    }
}
