//! Training and measuring the ensemble of randomized hierarchical cascades (thesis sect. 6.3-6.5):
//! the crops of the training set binned into the classifier's torus classes, the class hierarchy
//! on their LLR maps, the rejector pools, the class descriptions and a stored ensemble, assembled
//! into a [`Cascades`] model; and the evaluation of a model on held-out crops.
//!
//! Crops used: every rendered crop and every TUD crop with a torus point (µ, θ), mirrored ones
//! included, binned into the classifier's grid (8 views x 8 phases by default, the thesis's 64
//! MoBo classes of ch. 6; the data set's own classes are 12 x 16). LSP, PARSE and INRIA crops have
//! no torus point and take no part.

use crate::cascade::{best_class, Cascades, ClassInfo, Ensemble, Rejector, Scratch, Tree};
use crate::error::{Error, Result};
use crate::gradient::Binning;
use crate::hog::IntegralHistogram;
use crate::rng::Rng;
use crate::skeleton::{Pose2d, JOINT_COUNT};
use crate::train::classes::{summarise, Member, TorusGrid};
use crate::train::dataset::{Source, TrainingSet, CROP_BYTES};
use crate::train::datasets::{Dataset, Split};
use crate::train::hierarchy::{self, Hierarchy, HierarchyOptions};
use crate::train::llr::{ClassEdges, LlrMap};
use crate::train::rejectors::{self, BranchPool, LabelledCrops, RejectorOptions, TreeView, BACKGROUND};
use crate::window::{WINDOW_HEIGHT_PX, WINDOW_WIDTH_PX};
use std::time::Instant;

/// One crop of an evaluation set with what it should be classified as.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// The class.
    pub class: usize,
    /// Joints in window pixels.
    pub joints: Pose2d,
    /// Which joints are labelled.
    pub labelled: [bool; JOINT_COUNT],
}

/// Crops of one split and source group, binned into `grid`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ClassSet {
    /// The crops and their classes.
    pub crops: LabelledCrops,
    /// Per crop: joints and labels.
    pub truth: Vec<Truth>,
    /// Per crop: the 3D pose, where known (rendered crops).
    pub pose_3d: Vec<Option<crate::cascade::Pose3d>>,
}

impl ClassSet {
    /// Adds background windows (class [`BACKGROUND`], no joints, no 3D pose).
    pub fn push_background(&mut self, crops: &LabelledCrops) {
        for i in 0..crops.len() {
            self.crops.push(crops.crop(i), BACKGROUND);
            self.truth.push(Truth {
                class: BACKGROUND,
                joints: [[0.0; 2]; JOINT_COUNT],
                labelled: [false; JOINT_COUNT],
            });
            self.pose_3d.push(None);
        }
    }
}

/// Which crops of the training set to take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// Rendered people.
    Rendered,
    /// Real TUD pedestrians with a fitted torus point.
    Real,
    /// Both.
    All,
    /// Background windows (INRIA negatives), with class [`BACKGROUND`].
    Background,
}

/// The crops of `set` in `split` from `group` that have a torus point, with classes of `grid`
/// (or the background windows, for [`Group::Background`]).
pub fn class_set(set: &TrainingSet, grid: &TorusGrid, split: Split, group: Group) -> ClassSet {
    let mut out = ClassSet::default();
    let mut pixels = vec![0u8; CROP_BYTES];
    for e in &set.entries {
        if e.split != split {
            continue;
        }
        let class = match (group, e.source, e.torus) {
            (Group::Background, Source::Negative, _) => BACKGROUND,
            (Group::Rendered | Group::All, Source::Rendered, Some((mu, theta)))
            | (Group::Real | Group::All, Source::Real(Dataset::Tud), Some((mu, theta))) => grid.class_of(mu, theta),
            _ => continue,
        };
        set.pixels(e, &mut pixels);
        out.crops.push(&pixels, class);
        out.truth.push(Truth { class, joints: e.joints, labelled: e.visibility.map(|v| v > 0) });
        out.pose_3d.push(e.pose_3d);
    }
    out
}

/// Options of [`train`].
#[derive(Debug, Clone, PartialEq)]
pub struct CascadeOptions {
    /// The classifier's classes.
    pub grid: TorusGrid,
    /// The class hierarchy.
    pub hierarchy: HierarchyOptions,
    /// Rejector selection (its `keep` is the pool size trained).
    pub rejectors: RejectorOptions,
    /// Cascades in the stored ensemble.
    pub cascades: usize,
}

impl Default for CascadeOptions {
    /// 8 x 8 classes, the default hierarchy and rejector options, 300 stored cascades (the thesis
    /// found accuracy converged by about 300).
    fn default() -> Self {
        Self {
            grid: TorusGrid::thesis_mobo(),
            hierarchy: HierarchyOptions::default(),
            rejectors: RejectorOptions::default(),
            cascades: 300,
        }
    }
}

/// A trained model with what training found.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The model, weights in f32, pools of `keep` rejectors.
    pub model: Cascades,
    /// The hierarchy it was built on.
    pub hierarchy: Hierarchy,
    /// Every branch's pool and its scores.
    pub pools: Vec<BranchPool>,
    /// Seconds spent on the hierarchy and on the rejectors.
    pub seconds: (f32, f32),
}

/// Mean poses and torus centres of the classes of `train`.
pub fn class_infos(train: &ClassSet, grid: &TorusGrid) -> Vec<ClassInfo> {
    let mut members: Vec<Vec<Member<'_>>> = vec![Vec::new(); grid.len()];
    for (t, p) in train.truth.iter().zip(&train.pose_3d).filter(|(t, _)| t.class != BACKGROUND) {
        members[t.class].push(Member { joints: &t.joints, labelled: &t.labelled, pose_3d: p.as_ref(), torus: None });
    }
    members
        .iter()
        .enumerate()
        .map(|(c, m)| {
            let (mu, theta_rad) = grid.centre(c);
            let summary = summarise(m);
            let centre = [WINDOW_WIDTH_PX as f32 / 2.0, WINDOW_HEIGHT_PX as f32 / 2.0];
            ClassInfo {
                mu,
                theta_rad,
                pose_2d: summary.mean_2d.map(|j| j.unwrap_or(centre)),
                pose_3d: summary.mean_3d.unwrap_or([[0.0; 3]; JOINT_COUNT]),
            }
        })
        .collect()
}

/// Trains the cascades on `train`. `progress(stage, done, total)` reports the rejector selection.
///
/// # Errors
/// [`Error::InvalidOption`] for a class without crops (every class needs some) or bad options;
/// the errors of [`rejectors::select`] and [`Cascades::new`].
pub fn train(
    train: &ClassSet,
    options: &CascadeOptions,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<Trained> {
    let n = options.grid.len();
    let edges = ClassEdges::from_crops(&train.crops, n, options.rejectors.orientations)?;
    if let Some(empty) = edges.counts().iter().position(|&c| c == 0) {
        return Err(Error::InvalidOption {
            name: "class",
            value: empty.to_string(),
            expected: "training crops in every class of the grid",
        });
    }
    let t = Instant::now();
    let all: Vec<usize> = (0..n).collect();
    let p_all = edges.probability(&all, options.rejectors.tau).unwrap_or_default();
    let llr = |classes: &[usize]| {
        let p = edges.probability(classes, options.rejectors.tau)?;
        LlrMap::new(&p, &p_all).ok().map(|m| m.value)
    };
    let hierarchy = hierarchy::build(n, llr, &options.hierarchy)?;
    let hierarchy_s = t.elapsed().as_secs_f32();
    let t = Instant::now();
    let children: Vec<Vec<usize>> = hierarchy.nodes.iter().map(|n| n.children.clone()).collect();
    let classes: Vec<Vec<usize>> = hierarchy.nodes.iter().map(|n| n.classes.clone()).collect();
    let pools = rejectors::select(
        &train.crops,
        &TreeView { children: &children, classes: &classes },
        &options.rejectors,
        &|done, total| progress("rejectors", done, total),
    )?;
    let rejectors_s = t.elapsed().as_secs_f32();
    let mut node_pools: Vec<Vec<Rejector>> = vec![Vec::new(); children.len()];
    for p in &pools {
        node_pools[p.node] = p.rejectors.iter().map(|s| s.rejector.clone()).collect();
    }
    let sizes: Vec<usize> = node_pools.iter().map(Vec::len).collect();
    let ensemble = Ensemble::draw(&sizes, options.cascades, usize::MAX, &mut Rng::new(options.rejectors.seed ^ 0xC5C));
    let model = Cascades::new(
        Binning::from_options(&options.rejectors.binning)?,
        (options.grid.views(), options.grid.phases()),
        class_infos(train, &options.grid),
        Tree { children },
        node_pools,
        ensemble,
    )?
    .with_hist_grid(options.rejectors.hist_grid_px)?;
    Ok(Trained { model, hierarchy, pools, seconds: (hierarchy_s, rejectors_s) })
}

/// `model` with every pool cut to its `keep` best rejectors and a new stored ensemble of
/// `cascades` drawn from `seed` over them.
///
/// # Errors
/// As [`Cascades::new`].
pub fn truncated(model: &Cascades, keep: usize, cascades: usize, seed: u64) -> Result<Cascades> {
    let pools: Vec<Vec<Rejector>> =
        model.pools().iter().map(|p| p.iter().take(keep.max(1)).cloned().collect()).collect();
    let sizes: Vec<usize> = pools.iter().map(Vec::len).collect();
    let ensemble = Ensemble::draw(&sizes, cascades, usize::MAX, &mut Rng::new(seed));
    Cascades::new(*model.binning(), model.grid(), model.classes().to_vec(), model.tree().clone(), pools, ensemble)?
        .with_hist_grid(model.hist_grid_px())
}

/// Accuracy of a classifier on one evaluation set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    /// Crops scored.
    pub crops: usize,
    /// Fraction whose most-voted class is the true one.
    pub exact: f32,
    /// Fraction whose most-voted class is the true one or one of its 8 torus neighbours (thesis
    /// footnote 11).
    pub neighbour: f32,
    /// Fraction whose most-voted class has the true viewpoint (view bin).
    pub view: f32,
    /// Fraction with no vote at all (for background windows, the right answer: their `exact` is
    /// this too).
    pub no_vote: f32,
    /// Mean over crops of the mean distance, in window pixels, from the vote-weighted mean pose to
    /// the labelled joints (body height 96 px); crops without votes are left out.
    pub joint_error_px: f32,
    /// Mean rejector evaluations per crop.
    pub evaluations: f32,
}

/// Scores `predict(crop index) -> votes` on `set`.
pub fn score(
    set: &ClassSet,
    grid: &TorusGrid,
    mut predict: impl FnMut(usize) -> (Vec<u32>, Option<Pose2d>, usize),
) -> Metrics {
    let mut m = Metrics { crops: set.truth.len(), ..Metrics::default() };
    let (mut joint_sum, mut joint_n, mut evaluations) = (0.0f64, 0usize, 0usize);
    for (i, t) in set.truth.iter().enumerate() {
        let (votes, pose, evaluated) = predict(i);
        evaluations += evaluated;
        if t.class == BACKGROUND {
            // A background window is right when nothing votes.
            if best_class(&votes).is_none() {
                m.no_vote += 1.0;
                m.exact += 1.0;
            }
            continue;
        }
        match best_class(&votes) {
            Some(c) => {
                m.exact += f32::from(c == t.class);
                m.neighbour += f32::from(grid.same_or_neighbour(c, t.class));
                m.view += f32::from(grid.view_of(c) == grid.view_of(t.class));
            }
            None => m.no_vote += 1.0,
        }
        if let Some(p) = pose {
            let (mut s, mut k) = (0.0f32, 0usize);
            for ((p, q), &labelled) in p.iter().zip(&t.joints).zip(&t.labelled) {
                if labelled {
                    s += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                    k += 1;
                }
            }
            if k > 0 {
                joint_sum += f64::from(s / k as f32);
                joint_n += 1;
            }
        }
    }
    let n = m.crops.max(1) as f32;
    m.exact /= n;
    m.neighbour /= n;
    m.view /= n;
    m.no_vote /= n;
    m.joint_error_px = if joint_n > 0 { (joint_sum / joint_n as f64) as f32 } else { f32::NAN };
    m.evaluations = evaluations as f32 / n;
    m
}

/// Integral histograms of every crop of `set` (for evaluating many ensembles on the same crops).
/// Each is like the empty `template` (a model's is [`Cascades::histogram`]).
pub fn integrals(set: &ClassSet, template: &IntegralHistogram) -> Vec<IntegralHistogram> {
    let all: Vec<usize> = (0..set.crops.len()).collect();
    rejectors::integrals(&set.crops, &all, template, 1)
}

/// The metrics of the first `count` cascades of `ensemble` of `model` on `set` (whose integral
/// histograms are `hists`).
///
/// # Errors
/// The errors of [`Cascades::classify_with`].
pub fn evaluate(
    model: &Cascades,
    ensemble: &Ensemble,
    count: usize,
    set: &ClassSet,
    hists: &[IntegralHistogram],
    grid: &TorusGrid,
) -> Result<Metrics> {
    let mut scratch = Scratch::default();
    let mut failure = None;
    let metrics = score(set, grid, |i| match model.classify_with(ensemble, &hists[i], 0, 0, count, &mut scratch) {
        Ok(votes) => {
            let votes = votes.to_vec();
            let pose = model.mean_pose_2d(&votes);
            (votes, pose, scratch.evaluated)
        }
        Err(e) => {
            failure.get_or_insert(e);
            (Vec::new(), None, 0)
        }
    });
    match failure {
        Some(e) => Err(e),
        None => Ok(metrics),
    }
}

/// One row of an accuracy sweep: an ensemble size and pool limit on one evaluation set.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// The evaluation set's name.
    pub set: String,
    /// Rejectors per branch the cascades choose from, `n_h`.
    pub keep: usize,
    /// Cascades, `n_c`.
    pub cascades: usize,
    /// The accuracy.
    pub metrics: Metrics,
    /// Milliseconds per crop (classification only).
    pub ms_per_crop: f32,
}

/// Accuracy for every `n_h` in `keeps` and `n_c` in `counts` on every named set: for each `n_h`
/// one ensemble of `max(counts)` cascades is drawn from `seed` over the pools' first `n_h`
/// rejectors, and its first `n_c` cascades are scored.
///
/// # Errors
/// The errors of [`evaluate`].
pub fn sweep(
    model: &Cascades,
    sets: &[(&str, &ClassSet)],
    keeps: &[usize],
    counts: &[usize],
    seed: u64,
) -> Result<Vec<SweepRow>> {
    let grid = TorusGrid::new(model.grid().0, model.grid().1)?;
    let mut rows = Vec::new();
    let sizes = model.pool_sizes();
    let most = counts.iter().copied().max().unwrap_or(1);
    for &(name, set) in sets {
        let hists = integrals(set, &model.histogram());
        for &keep in keeps {
            let ensemble = Ensemble::draw(&sizes, most, keep, &mut Rng::new(seed));
            for &count in counts {
                let t = Instant::now();
                let metrics = evaluate(model, &ensemble, count, set, &hists, &grid)?;
                let ms_per_crop = t.elapsed().as_secs_f32() * 1000.0 / set.crops.len().max(1) as f32;
                rows.push(SweepRow { set: name.to_string(), keep, cascades: count, metrics, ms_per_crop });
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A synthetic crop of class `k` of 4: a bright 24x24 square at the top (classes 0, 1) or at
    /// the bottom (2, 3) of the window, holding vertical (0, 2) or horizontal (1, 3) stripes, on
    /// noise, jittered by a few pixels.
    pub(crate) fn crop(k: usize, rng: &mut Rng) -> Vec<u8> {
        let mut px: Vec<u8> = (0..CROP_BYTES).map(|_| 100 + rng.below(30) as u8).collect();
        let (x0, y0) = (36 + rng.below(5) as usize, if k < 2 { 30 } else { 100 } + rng.below(5) as usize);
        for y in y0..y0 + 24 {
            for x in x0..x0 + 24 {
                let stripe = if k % 2 == 0 { (x - x0) / 4 } else { (y - y0) / 4 };
                px[y * WINDOW_WIDTH_PX + x] = if stripe % 2 == 0 { 240 } else { 10 };
            }
        }
        px
    }

    pub(crate) fn set(per_class: usize, seed: u64) -> ClassSet {
        let mut rng = Rng::new(seed);
        let mut out = ClassSet::default();
        for i in 0..4 * per_class {
            let k = i % 4;
            out.crops.push(&crop(k, &mut rng), k);
            out.truth.push(Truth { class: k, joints: [[k as f32, 50.0]; JOINT_COUNT], labelled: [true; JOINT_COUNT] });
            out.pose_3d.push(None);
        }
        out
    }

    fn options() -> CascadeOptions {
        CascadeOptions {
            grid: TorusGrid::new(2, 2).unwrap(),
            hierarchy: HierarchyOptions { threshold: None, max_branches: Some(2) },
            rejectors: RejectorOptions { candidates: 40, keep: 10, max_per_class: 30, ..RejectorOptions::default() },
            cascades: 50,
        }
    }

    #[test]
    fn four_synthetic_classes_build_the_expected_tree_and_are_told_apart() {
        let train_set = set(30, 1);
        let trained = train(&train_set, &options(), &|_, _, _| {}).unwrap();
        // The top-square classes and the bottom-square classes pair up under the root.
        let h = &trained.hierarchy;
        let root = &h.nodes[h.root()];
        let groups: Vec<&Vec<usize>> = root.children.iter().map(|&c| &h.nodes[c].classes).collect();
        assert!(groups.contains(&&vec![0, 1]) && groups.contains(&&vec![2, 3]), "{groups:?}");
        assert_eq!(trained.pools.len(), 6);
        // Every branch found a nearly perfect block.
        for p in &trained.pools {
            assert!(p.rejectors[0].distance < 0.1, "branch {}: {:?}", p.node, p.rejectors[0].distance);
            assert!(p.rejectors.windows(2).all(|w| w[0].distance <= w[1].distance));
        }
        // The root's branches look at the squares: the best block of the {0, 1} branch overlaps
        // the top square or the bottom one (either tells top from bottom).
        let test = set(10, 2);
        let grid = options().grid;
        let hists = integrals(&test, &trained.model.histogram());
        let m = evaluate(&trained.model, trained.model.ensemble(), 50, &test, &hists, &grid).unwrap();
        assert!(m.exact > 0.95, "{m:?}");
        assert!(m.joint_error_px < 0.5, "{m:?}");
        // Mean poses come from the training crops' joints.
        assert_eq!(trained.model.classes()[3].pose_2d[0], [3.0, 50.0]);
    }

    #[test]
    fn the_pictures_are_written() {
        let train_set = set(10, 5);
        let trained = train(&train_set, &options(), &|_, _, _| {}).unwrap();
        let dir = std::env::temp_dir().join(format!("cascade-sheets-{}", std::process::id()));
        let test = set(4, 6);
        let paths =
            crate::train::cascade_sheets::write(&dir, &train_set, &trained, &[("test", &test)], 0.02, 1).unwrap();
        assert_eq!(paths.len(), 5);
        let branches = image::open(&paths[0]).unwrap();
        // Three inner nodes (root and two pairs), two branches each.
        assert_eq!((branches.width(), branches.height()), (2 * 100, 3 * 164));
        let csv = std::fs::read_to_string(&paths[4]).unwrap();
        // A header and 13 counts for the one pool limit (10) the synthetic pools allow.
        assert_eq!(csv.lines().count(), 1 + 13);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn training_is_deterministic_and_does_not_depend_on_the_threads() {
        let train_set = set(12, 3);
        let mut one = options();
        one.rejectors.threads = 1;
        let a = train(&train_set, &options(), &|_, _, _| {}).unwrap();
        let b = train(&train_set, &one, &|_, _, _| {}).unwrap();
        assert_eq!(a.model, b.model);
        let mut other = options();
        other.rejectors.seed = 2;
        assert_ne!(train(&train_set, &other, &|_, _, _| {}).unwrap().model, a.model);
        // Truncated pools and a new ensemble.
        let t = truncated(&a.model, 3, 20, 5).unwrap();
        assert!(t.pool_sizes().iter().all(|&n| n <= 3));
        assert_eq!(t.ensemble().len(), 20);
    }

    #[test]
    fn background_windows_as_negatives_teach_the_cascades_to_reject_them() {
        // Noise windows without a square: the pose-only cascades vote on them (every window reaches
        // some class), the cascades trained with them as negatives mostly do not.
        let noise = |n: usize, seed: u64| {
            let mut rng = Rng::new(seed);
            let mut out = ClassSet::default();
            for _ in 0..n {
                let px: Vec<u8> = (0..CROP_BYTES).map(|_| 100 + rng.below(30) as u8).collect();
                out.crops.push(&px, BACKGROUND);
                out.truth.push(Truth {
                    class: BACKGROUND,
                    joints: [[0.0; 2]; JOINT_COUNT],
                    labelled: [false; JOINT_COUNT],
                });
                out.pose_3d.push(None);
            }
            out
        };
        let mut with = set(20, 7);
        with.push_background(&noise(60, 8).crops);
        let grid = options().grid;
        let (test_people, test_bg) = (set(6, 9), noise(24, 10));
        let rate = |trained: &Trained, s: &ClassSet| {
            let hists = integrals(s, &trained.model.histogram());
            evaluate(&trained.model, trained.model.ensemble(), 50, s, &hists, &grid).unwrap()
        };
        let pose_only = train(&set(20, 7), &options(), &|_, _, _| {}).unwrap();
        assert!(rate(&pose_only, &test_bg).no_vote < 0.5, "{:?}", rate(&pose_only, &test_bg));
        let mut o = options();
        o.rejectors.max_background = 60;
        let detector = train(&with, &o, &|_, _, _| {}).unwrap();
        let bg_metrics = rate(&detector, &test_bg);
        assert!(bg_metrics.exact > 0.9 && bg_metrics.no_vote == bg_metrics.exact, "{bg_metrics:?}");
        assert!(rate(&detector, &test_people).exact > 0.9, "{:?}", rate(&detector, &test_people));
        // Background windows take no part in the class descriptions.
        assert_eq!(detector.model.classes()[3].pose_2d[0], [3.0, 50.0]);
    }

    #[test]
    fn a_class_without_crops_is_an_error() {
        let mut s = set(5, 4);
        let keep: Vec<usize> = (0..s.truth.len()).filter(|&i| s.truth[i].class != 2).collect();
        let mut crops = LabelledCrops::default();
        for &i in &keep {
            crops.push(s.crops.crop(i), s.crops.classes[i]);
        }
        s.crops = crops;
        s.truth = keep.iter().map(|&i| s.truth[i].clone()).collect();
        s.pose_3d = vec![None; keep.len()];
        assert!(matches!(train(&s, &options(), &|_, _, _| {}), Err(Error::InvalidOption { name: "class", .. })));
    }
}
