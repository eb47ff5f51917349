//! Rejector selection (thesis sect. 6.3.2, algorithm 7): for every branch b of every node n of the
//! class tree, candidate HOG blocks are sampled where the branch's edges differ from the node's,
//! a linear SVM is trained on each, and the blocks that best tell the branch's classes from their
//! siblings' are kept, ranked.
//!
//! Per branch b (classes C_b) of node n (classes C_n):
//!
//! 1. the proposal is the LLR map L(C_b, C_n) floored as in [`LlrMap::proposal`] (eq. 6.7): `n_H`
//!    block *centres* are drawn from it, each with a shape drawn uniformly from Ψ (eqs. 6.9-6.10;
//!    18 shapes: widths 16/24/32, 2x2 or 3x3 cells, aspects 1:1, 1:2, 2:1), the block shifted
//!    inside the window where it would stick out;
//! 2. positives are the node's crops of C_b, negatives its crops of C_n \ C_b (at most
//!    [`RejectorOptions::max_per_class`] crops of each class are used, drawn at random, so that the
//!    big nodes near the root stay affordable);
//! 3. one random split per branch puts 2/3 of them in the SVM's training set and 1/3 out of bag;
//!    a linear SVM ([`crate::train::svm`], classes weighted to balance) is trained on the first and
//!    scored on the second; the threshold is the out-of-bag ROC point nearest (FP 0, TP 1)
//!    ([`roc_threshold`]) and that distance ranks the block;
//! 4. the `n_h` = [`RejectorOptions::keep`] best are kept, best first. The weak classifier accepts
//!    iff `w·h + b >= τ`, stored as `w·h >= τ - b` (the thesis's parity is the sign of the SVM's
//!    labels: positives are always the branch's own classes here).
//!
//! The crops' integral histograms are computed once per node and shared by its branches;
//! candidates are spread over the worker threads, each candidate with its own generator forked
//! from the seed by (branch, candidate), so results do not depend on the thread count.

use crate::cascade::Rejector;
use crate::error::{Error, Result};
use crate::gradient::{Binning, BinningOptions, VOTE_SCALE};
use crate::hog::{BlockShape, IntegralHistogram, L2_HYS_CLIP, L2_HYS_EPS};
use crate::image::GrayImage;
use crate::rng::Rng;
use crate::train::dataset::CROP_BYTES;
use crate::train::llr::{ClassEdges, LlrMap, DEFAULT_TAU};
use crate::train::svm::{self, roc_threshold, SvmOptions};
use crate::window::{WINDOW_HEIGHT_PX as H, WINDOW_WIDTH_PX as W};
use std::collections::HashMap;

/// The class of a background window among [`LabelledCrops`]: a negative at every branch.
pub const BACKGROUND: usize = usize::MAX;

/// Aligned gray crops with their class ([`BACKGROUND`] for a window without a person), the
/// training input of the rejectors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabelledCrops {
    /// `CROP_BYTES` per crop.
    pub pixels: Vec<u8>,
    /// The class of each crop.
    pub classes: Vec<usize>,
}

impl LabelledCrops {
    /// Number of crops.
    pub fn len(&self) -> usize {
        self.classes.len()
    }

    /// Whether there is no crop.
    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// The pixels of crop `i`.
    pub fn crop(&self, i: usize) -> &[u8] {
        &self.pixels[i * CROP_BYTES..][..CROP_BYTES]
    }

    /// Adds a crop.
    pub fn push(&mut self, pixels: &[u8], class: usize) {
        self.pixels.extend_from_slice(pixels);
        self.classes.push(class);
    }
}

/// Options of [`select`].
#[derive(Debug, Clone, PartialEq)]
pub struct RejectorOptions {
    /// Candidate blocks tried per branch, `n_H` (the thesis: 2,500).
    pub candidates: usize,
    /// Rejectors kept per branch, `n_h` (the thesis: up to 400).
    pub keep: usize,
    /// At most this many crops of each class take part at a node.
    pub max_per_class: usize,
    /// At most this many [`BACKGROUND`] windows join every node's crops, as negatives of each of
    /// its branches (thesis sect. 7.2: what lets the cascades reject windows without a person);
    /// 0 leaves them out (the pose-only classifier of ch. 6).
    pub max_background: usize,
    /// HOG orientation binning.
    pub binning: BinningOptions,
    /// The histogram grid in pixels ([`IntegralHistogram::with_grid`]): blocks are placed and
    /// shaped on it (Ψ cut to [`BlockShape::thesis_space_on_grid`]). 4 by default, what the
    /// detector's models use; 1 places blocks at any pixel, as the ch. 6 classifier `cascades-v1`.
    pub hist_grid_px: usize,
    /// The SVM (class weights are set per branch to balance its positives and negatives).
    pub svm: SvmOptions,
    /// τ of eq. 6.3 for the proposal maps.
    pub tau: f32,
    /// Orientation channels n_θ of the LLR maps (eqs. 6.1-6.6) behind the proposals and the class
    /// hierarchy: 1, plain gradient magnitude, as the thesis on MoBo (measured against 4 in
    /// `models/README.md`).
    pub orientations: usize,
    /// The floor ε added to the proposal (a fraction of its largest value).
    pub proposal_floor: f32,
    /// Seed of every random choice.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
}

impl Default for RejectorOptions {
    /// 2,500 candidates and 400 kept per branch as in the thesis, at most 120 crops a class per
    /// node, no background windows, 9 unsigned bins, `C` = 0.1 with the squared hinge, τ = 0.02, one
    /// orientation channel, a 5 % proposal floor,
    /// two threads.
    fn default() -> Self {
        Self {
            candidates: 2500,
            keep: 400,
            max_per_class: 120,
            max_background: 0,
            binning: BinningOptions::default(),
            hist_grid_px: 4,
            svm: SvmOptions { c: 0.1, ..SvmOptions::default() },
            tau: DEFAULT_TAU,
            orientations: 1,
            proposal_floor: 0.05,
            seed: 1,
            threads: 2,
        }
    }
}

/// A selected rejector with its out-of-bag quality.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// The rejector.
    pub rejector: Rejector,
    /// Distance of its OOB ROC point to (0, 1): the ranking key.
    pub distance: f32,
    /// OOB false-positive rate at the cut.
    pub fpr: f32,
    /// OOB true-positive rate at the cut.
    pub tpr: f32,
}

/// What one branch got.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchPool {
    /// The tree node the branch leads to.
    pub node: usize,
    /// The kept rejectors, best first.
    pub rejectors: Vec<Scored>,
    /// Positive and negative crops used.
    pub examples: (usize, usize),
    /// Candidates that produced a usable rejector.
    pub usable: usize,
}

/// The tree as (children of each node, classes under each node), root last; from
/// [`crate::train::hierarchy::Hierarchy`].
pub struct TreeView<'a> {
    /// Children per node.
    pub children: &'a [Vec<usize>],
    /// Classes under each node.
    pub classes: &'a [Vec<usize>],
}

/// Draws from a discrete distribution by its cumulative sums.
fn draw(cdf: &[f32], rng: &mut Rng) -> usize {
    let total = cdf.last().copied().unwrap_or(0.0);
    let t = rng.next_f32() * total;
    cdf.partition_point(|&c| c <= t).min(cdf.len().saturating_sub(1))
}

/// Selects the rejector pools of every branch of `tree`. `progress(done, total)` is called as
/// branches finish.
///
/// # Errors
/// [`Error::InvalidOption`] for bad options, crops of a class outside the tree or a branch without
/// positives or negatives.
pub fn select(
    crops: &LabelledCrops,
    tree: &TreeView<'_>,
    options: &RejectorOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<BranchPool>> {
    let invalid =
        |name: &'static str, value: String, expected: &'static str| Error::InvalidOption { name, value, expected };
    if options.candidates == 0 || options.keep == 0 || options.max_per_class == 0 || options.threads == 0 {
        return Err(invalid(
            "candidates/keep/max_per_class/threads",
            format!("{}/{}/{}/{}", options.candidates, options.keep, options.max_per_class, options.threads),
            "all at least 1",
        ));
    }
    if !(options.proposal_floor.is_finite() && options.proposal_floor > 0.0) {
        return Err(invalid("proposal_floor", options.proposal_floor.to_string(), "a positive fraction"));
    }
    let binning = Binning::from_options(&options.binning)?;
    let classes = tree.classes.iter().flatten().max().map_or(0, |m| m + 1);
    if let Some(&c) = crops.classes.iter().find(|&&c| c >= classes && c != BACKGROUND) {
        return Err(invalid("class", c.to_string(), "classes of the tree's leaves, or BACKGROUND"));
    }
    let background: Vec<usize> = (0..crops.len()).filter(|&i| crops.classes[i] == BACKGROUND).collect();
    let edges = ClassEdges::from_crops(crops, classes, options.orientations)?;
    let template = IntegralHistogram::with_grid(binning, options.hist_grid_px)?;
    let shapes: Vec<BlockShape> = BlockShape::thesis_space_on_grid(options.hist_grid_px).collect();
    let inner: Vec<usize> = (0..tree.children.len()).filter(|&n| !tree.children[n].is_empty()).collect();
    let total: usize = inner.iter().map(|&n| tree.children[n].len()).sum();
    let mut done = 0usize;
    let mut out = Vec::with_capacity(total);
    let mut rng = Rng::new(options.seed);
    for &node in &inner {
        // The node's crops: at most max_per_class of each of its classes.
        let mut node_rng = rng.fork(node as u64);
        let mut by_class: Vec<Vec<usize>> = vec![Vec::new(); classes];
        for (i, &c) in crops.classes.iter().enumerate() {
            if tree.classes[node].contains(&c) {
                by_class[c].push(i);
            }
        }
        let mut members: Vec<usize> = Vec::new();
        for list in &mut by_class {
            for k in 0..list.len() {
                let j = k + node_rng.below((list.len() - k) as u32) as usize;
                list.swap(k, j);
            }
            members.extend(list.iter().take(options.max_per_class));
        }
        // Background windows: a fresh random subset per node.
        let mut pool = background.clone();
        let take = options.max_background.min(pool.len());
        for k in 0..take {
            let j = k + node_rng.below((pool.len() - k) as u32) as usize;
            pool.swap(k, j);
        }
        members.extend(&pool[..take]);
        members.sort_unstable();
        let table = CornerTable::new(crops, &members, &template, options.threads);
        let p_node = edges
            .probability(&tree.classes[node], options.tau)
            .ok_or_else(|| invalid("node", node.to_string(), "a node whose classes have crops"))?;
        for &child in &tree.children[node] {
            let pool = branch(
                crops,
                &members,
                &table,
                &tree.classes[child],
                &edges,
                &p_node,
                &shapes,
                options,
                node_rng.fork(child as u64),
            )
            .map_err(|e| match e {
                Error::InvalidOption { name: "labels", value, .. } => invalid(
                    "branch",
                    format!("node {node} -> {child}: {value}"),
                    "branches with both positive and negative crops",
                ),
                e => e,
            })?;
            out.push(BranchPool { node: child, ..pool });
            done += 1;
            progress(done, total);
        }
    }
    Ok(out)
}

/// The integral histograms of the crops `members` (each like the empty `template`), computed on
/// `threads` threads.
pub(crate) fn integrals(
    crops: &LabelledCrops,
    members: &[usize],
    template: &IntegralHistogram,
    threads: usize,
) -> Vec<IntegralHistogram> {
    let chunk = members.len().div_ceil(threads).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = members
            .chunks(chunk)
            .map(|part| {
                s.spawn(move || {
                    part.iter()
                        .map(|&i| {
                            let mut h = template.clone();
                            // A crop is always 96x160.
                            if let Ok(img) = GrayImage::from_vec(W, H, crops.crop(i).to_vec()) {
                                h.compute(&img);
                            }
                            h
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
    })
}

/// [`crate::hog::l2_hys`] of `v / VOTE_SCALE`, in place, for the raw cell sums `v` (vote units), equal up to
/// float rounding: one reciprocal where [`crate::hog::l2_hys`] divides every value, and sums in eight lanes
/// that vectorise. Why: it was a fifth of rejector selection's time (perf), called once per crop
/// per candidate block.
fn l2_hys_votes(v: &mut [f32]) {
    fn sum_sq(v: &[f32]) -> f32 {
        let mut lanes = [0.0f32; 8];
        let chunks = v.chunks_exact(8);
        let tail: f32 = chunks.remainder().iter().map(|x| x * x).sum();
        for c in chunks {
            for l in 0..8 {
                lanes[l] += c[l] * c[l];
            }
        }
        lanes.iter().sum::<f32>() + tail
    }
    // 1 / VOTE_SCALE is a power of two: exact.
    let unit = 1.0 / VOTE_SCALE;
    let n = (sum_sq(v) * unit * unit + L2_HYS_EPS * L2_HYS_EPS).sqrt();
    let r = unit / n;
    v.iter_mut().for_each(|x| *x *= r);
    let before = sum_sq(v);
    v.iter_mut().for_each(|x| *x = x.min(L2_HYS_CLIP));
    let after = sum_sq(v);
    if after > 0.0 {
        let k = (before / after).sqrt();
        v.iter_mut().for_each(|x| *x *= k);
    }
}

/// Crops whose integral histograms are computed at a time while a [`CornerTable`] is filled: bounds
/// the crop-major copies held at once (about 50 KB each on the 4 px grid, 0.7 MB on the 1 px one).
const TABLE_CHUNK: usize = 256;

/// A node's integral histograms laid out corner-major: for every grid corner of the window, the
/// corner vectors (`bins` wrapping sums) of all the node's crops one after the other.
///
/// Why: a candidate block reads `(cells + 1)²` corners of every crop. Crop by crop, from one
/// integral histogram per crop (hundreds of MB per node near the root), every crop cost that many
/// cache misses, and reading blocks was about 60 % of rejector selection (perf, 2,500 candidates a
/// branch). Corner-major, the same reads are `(cells + 1)²` sequential streams.
pub(crate) struct CornerTable {
    crops: usize,
    bins: usize,
    grid: usize,
    /// Usable width and height in pixels (whole cells of the grid).
    width: usize,
    height: usize,
    corners_x: usize,
    /// Corner `(cx, cy)` of crop `k`, bin `b`: `data[((cy * corners_x + cx) * crops + k) * bins + b]`.
    data: Vec<u32>,
}

impl CornerTable {
    /// The table of the crops `members` of `crops`, each histogram like the empty `template`,
    /// computed on `threads` threads.
    pub(crate) fn new(crops: &LabelledCrops, members: &[usize], template: &IntegralHistogram, threads: usize) -> Self {
        let (bins, stride, grid) = (template.binning().bins(), template.binning().stride(), template.grid());
        let (corners_x, corners_y) = (W / grid + 1, H / grid + 1);
        let n = members.len();
        let column = n * bins;
        let mut data = vec![0u32; corners_x * corners_y * column];
        if column == 0 {
            return Self { crops: 0, bins, grid, width: W / grid * grid, height: H / grid * grid, corners_x, data };
        }
        for (c, part) in members.chunks(TABLE_CHUNK).enumerate() {
            let hists = integrals(crops, part, template, threads);
            let first = c * TABLE_CHUNK * bins;
            let per = (corners_x * corners_y).div_ceil(threads.max(1)).max(1);
            std::thread::scope(|s| {
                for (t, columns) in data.chunks_mut(per * column).enumerate() {
                    let hists = &hists;
                    s.spawn(move || {
                        for (j, col) in columns.chunks_exact_mut(column).enumerate() {
                            let at = (t * per + j) * stride;
                            let out = &mut col[first..][..hists.len() * bins];
                            for (h, o) in hists.iter().zip(out.chunks_exact_mut(bins)) {
                                // An uncomputed histogram (never: crops are 96x160) reads as zeros.
                                if let Some(v) = h.data().get(at..at + bins) {
                                    o.copy_from_slice(v);
                                }
                            }
                        }
                    });
                }
            });
        }
        Self { crops: n, bins, grid, width: W / grid * grid, height: H / grid * grid, corners_x, data }
    }

    /// Appends to `out`, for each crop index `k` of `which` (into the table's crops), the
    /// descriptor of the block of `shape` at (x, y): [`IntegralHistogram::block`] on that crop's
    /// histogram, up to float rounding ([`l2_hys_votes`]). False (nothing written) when the
    /// block is off the grid or outside the window.
    pub(crate) fn blocks(&self, x: usize, y: usize, shape: &BlockShape, which: &[usize], out: &mut Vec<f32>) -> bool {
        let s = self.grid;
        let (w, h) = (shape.width_px(), shape.height_px());
        if !shape.on_grid(s) || x % s != 0 || y % s != 0 || x + w > self.width || y + h > self.height {
            return false;
        }
        let (c, bins, n) = (shape.cells(), self.bins, self.crops);
        // Column offsets of the (c + 1)² corners; at most 5 x 5 (cells <= 4).
        let mut base = [0usize; 25];
        for j in 0..=c {
            for i in 0..=c {
                let (cx, cy) = ((x + i * w / c) / s, (y + j * h / c) / s);
                base[j * (c + 1) + i] = (cy * self.corners_x + cx) * n * bins;
            }
        }
        let dims = shape.descriptor_len(bins);
        for &k in which {
            let at = out.len();
            out.resize(at + dims, 0.0);
            let o = &mut out[at..];
            let off = k * bins;
            for cy in 0..c {
                for cx in 0..c {
                    let corner = |i: usize, j: usize| &self.data[base[j * (c + 1) + i] + off..][..bins];
                    let (a, b) = (corner(cx, cy), corner(cx + 1, cy));
                    let (cc, d) = (corner(cx, cy + 1), corner(cx + 1, cy + 1));
                    let cell = &mut o[(cy * c + cx) * bins..][..bins];
                    for m in 0..bins {
                        cell[m] = d[m].wrapping_sub(b[m]).wrapping_sub(cc[m]).wrapping_add(a[m]) as f32;
                    }
                }
            }
            l2_hys_votes(o);
        }
        true
    }
}

#[allow(clippy::too_many_arguments)]
fn branch(
    crops: &LabelledCrops,
    members: &[usize],
    table: &CornerTable,
    positive_classes: &[usize],
    edges: &ClassEdges,
    p_node: &[f32],
    shapes: &[BlockShape],
    options: &RejectorOptions,
    mut rng: Rng,
) -> Result<BranchPool> {
    let labels: Vec<bool> = members.iter().map(|&i| positive_classes.contains(&crops.classes[i])).collect();
    let positives = labels.iter().filter(|&&l| l).count();
    let negatives = labels.len() - positives;
    if positives == 0 || negatives == 0 {
        return Err(Error::InvalidOption {
            name: "labels",
            value: format!("{positives} positive and {negatives} negative crops"),
            expected: "both",
        });
    }
    // The proposal of block centres.
    let p_b = edges.probability(positive_classes, options.tau).ok_or_else(|| Error::InvalidOption {
        name: "labels",
        value: "no crops for the branch's classes".into(),
        expected: "both",
    })?;
    let map = LlrMap::new(&p_b, p_node)?;
    let max = map.value.iter().fold(0.0f32, |m, &v| m.max(v)).max(1e-6);
    let mut acc = 0.0f32;
    let cdf: Vec<f32> = map
        .proposal(0.0)
        .iter()
        .map(|&v| {
            acc += v + options.proposal_floor * max;
            acc
        })
        .collect();
    // One 2/3 - 1/3 split for every candidate of the branch, stratified by label.
    let mut in_bag = vec![false; labels.len()];
    for want in [true, false] {
        let mut idx: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == want).collect();
        for k in 0..idx.len() {
            let j = k + rng.below((idx.len() - k) as u32) as usize;
            idx.swap(k, j);
        }
        // At least one of each label on each side when there are two or more.
        let bag = ((idx.len() * 2).div_ceil(3)).min(idx.len().saturating_sub(1)).max(1);
        for &i in &idx[..bag] {
            in_bag[i] = true;
        }
    }
    let bag_index: Vec<usize> = (0..labels.len()).filter(|&i| in_bag[i]).collect();
    let oob_index: Vec<usize> = (0..labels.len()).filter(|&i| !in_bag[i]).collect();
    let bag_labels: Vec<bool> = bag_index.iter().map(|&i| labels[i]).collect();
    let oob_labels: Vec<bool> = oob_index.iter().map(|&i| labels[i]).collect();
    let bag_pos = bag_labels.iter().filter(|&&l| l).count().max(1);
    let bag_neg = (bag_labels.len() - bag_pos).max(1);
    let svm_options = SvmOptions {
        positive_weight: options.svm.positive_weight * (bag_labels.len() as f32 / (2.0 * bag_pos as f32)),
        negative_weight: options.svm.negative_weight * (bag_labels.len() as f32 / (2.0 * bag_neg as f32)),
        ..options.svm.clone()
    };
    let bins = options.binning.bins;
    // The candidates, drawn up front so that they do not depend on the threads.
    let candidates: Vec<(usize, usize, BlockShape, Rng)> = (0..options.candidates)
        .map(|k| {
            let centre = draw(&cdf, &mut rng);
            let shape = *rng.pick(shapes);
            let (cx, cy) = (centre % W, centre / W);
            // Snapped down onto the histogram grid (the window's sides are multiples of it).
            let g = options.hist_grid_px;
            let x = cx.saturating_sub(shape.width_px() / 2).min(W - shape.width_px()) / g * g;
            let y = cy.saturating_sub(shape.height_px() / 2).min(H - shape.height_px()) / g * g;
            (x, y, shape, rng.fork(k as u64))
        })
        .collect();
    // On a coarse grid the proposal often draws a block again (2,500 draws, a few thousand places
    // on the 4 px grid): a repeat takes the first draw's rejector instead of training its own.
    let mut first_of: HashMap<(usize, usize, BlockShape), usize> = HashMap::with_capacity(candidates.len());
    let origin: Vec<usize> = candidates
        .iter()
        .enumerate()
        .map(|(k, (x, y, shape, _))| *first_of.entry((*x, *y, *shape)).or_insert(k))
        .collect();
    let unique: Vec<usize> = (0..candidates.len()).filter(|&k| origin[k] == k).collect();
    let chunk = unique.len().div_ceil(options.threads).max(1);
    let trained: Vec<Option<Scored>> = std::thread::scope(|s| {
        let handles: Vec<_> = unique
            .chunks(chunk)
            .map(|part| {
                let (bag_labels, oob_labels, svm_options) = (&bag_labels, &oob_labels, &svm_options);
                let (bag_index, oob_index, candidates) = (&bag_index, &oob_index, &candidates);
                s.spawn(move || {
                    let mut bag = Vec::new();
                    let mut oob = Vec::new();
                    let mut scores = Vec::new();
                    part.iter()
                        .map(|&k| {
                            let (x, y, shape, rng) = &candidates[k];
                            let dims = shape.descriptor_len(bins);
                            bag.clear();
                            oob.clear();
                            if !(table.blocks(*x, *y, shape, bag_index, &mut bag)
                                && table.blocks(*x, *y, shape, oob_index, &mut oob))
                            {
                                return None;
                            }
                            let (model, _) = svm::train(&bag, dims, bag_labels, svm_options, &mut rng.clone()).ok()?;
                            scores.clear();
                            scores.extend(oob.chunks_exact(dims).map(|v| model.decision(v)));
                            let (tau, fpr, tpr) = roc_threshold(&scores, oob_labels);
                            let cut = tau - model.bias;
                            if !cut.is_finite() {
                                return None;
                            }
                            Some(Scored {
                                rejector: Rejector { x: *x, y: *y, shape: *shape, weights: model.weights, cut },
                                distance: (fpr * fpr + (1.0 - tpr) * (1.0 - tpr)).sqrt(),
                                fpr,
                                tpr,
                            })
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
    });
    let mut slot = vec![usize::MAX; candidates.len()];
    for (j, &k) in unique.iter().enumerate() {
        slot[k] = j;
    }
    let results: Vec<Option<Scored>> = origin.iter().map(|&k| trained[slot[k]].clone()).collect();
    let mut scored: Vec<Scored> = results.into_iter().flatten().collect();
    let usable = scored.len();
    // Stable: ties keep the drawing order, so the ranking is reproducible.
    scored.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    scored.truncate(options.keep);
    if scored.is_empty() {
        return Err(Error::InvalidOption {
            name: "branch",
            value: format!("none of {} candidates gave a usable rejector", options.candidates),
            expected: "separable classes",
        });
    }
    Ok(BranchPool { node: 0, rejectors: scored, examples: (positives, negatives), usable })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Class 0: vertical stripes in a 16x32 patch at (20, 60); class 1: the same patch flat.
    fn crops(n: usize, seed: u64) -> LabelledCrops {
        let mut rng = Rng::new(seed);
        let mut out = LabelledCrops::default();
        for i in 0..2 * n {
            let k = i % 2;
            let mut px: Vec<u8> = (0..CROP_BYTES).map(|_| 110 + rng.below(20) as u8).collect();
            if k == 0 {
                for y in 60..92 {
                    for x in 20..36 {
                        px[y * W + x] = if (x / 3) % 2 == 0 { 230 } else { 20 };
                    }
                }
            }
            out.push(&px, k);
        }
        out
    }

    #[test]
    fn a_separable_branch_gets_blocks_on_its_edges() {
        let c = crops(40, 1);
        let children = vec![vec![], vec![], vec![0, 1]];
        let classes = vec![vec![0], vec![1], vec![0, 1]];
        let options = RejectorOptions { candidates: 60, keep: 5, ..RejectorOptions::default() };
        let pools = select(&c, &TreeView { children: &children, classes: &classes }, &options, &|_, _| {}).unwrap();
        assert_eq!(pools.len(), 2);
        assert_eq!(pools[0].examples, (40, 40));
        for p in &pools {
            let best = &p.rejectors[0];
            assert_eq!((best.fpr, best.tpr, best.distance), (0.0, 1.0, 0.0), "branch {}", p.node);
            // The block overlaps the striped patch.
            let r = &best.rejector;
            assert!(r.x < 36 && r.x + r.shape.width_px() > 20 && r.y < 92 && r.y + r.shape.height_px() > 60, "{r:?}");
            assert_eq!(p.rejectors.len(), 5);
        }
        // Most candidates sit where the LLR map says the classes differ: near the patch.
        let near = pools[0]
            .rejectors
            .iter()
            .filter(|s| {
                let r = &s.rejector;
                r.x < 40 && r.x + r.shape.width_px() > 16 && r.y < 96 && r.y + r.shape.height_px() > 56
            })
            .count();
        assert_eq!(near, 5);
    }

    #[test]
    fn a_block_drawn_twice_gets_the_first_draws_rejector() {
        let c = crops(20, 4);
        let children = vec![vec![], vec![], vec![0, 1]];
        let classes = vec![vec![0], vec![1], vec![0, 1]];
        let options = RejectorOptions { candidates: 300, keep: 300, ..RejectorOptions::default() };
        let pools = select(&c, &TreeView { children: &children, classes: &classes }, &options, &|_, _| {}).unwrap();
        let mut repeats = 0;
        for p in &pools {
            for (i, a) in p.rejectors.iter().enumerate() {
                for b in &p.rejectors[..i] {
                    let (ra, rb) = (&a.rejector, &b.rejector);
                    if (ra.x, ra.y, ra.shape) == (rb.x, rb.y, rb.shape) {
                        assert_eq!(a, b);
                        repeats += 1;
                    }
                }
            }
        }
        // 300 draws concentrated on one patch, on the 4 px grid: repeats are certain.
        assert!(repeats > 0);
    }

    #[test]
    fn the_corner_table_reads_the_blocks_the_histograms_do() {
        let c = crops(6, 3);
        let binning = Binning::from_options(&BinningOptions::default()).unwrap();
        let bins = binning.bins();
        for grid in [1usize, 4] {
            let template = IntegralHistogram::with_grid(binning, grid).unwrap();
            // A subset in another order than the crops'.
            let members: Vec<usize> = vec![7, 0, 3, 11, 4, 9];
            let table = CornerTable::new(&c, &members, &template, 2);
            let hists = integrals(&c, &members, &template, 1);
            let mut rng = Rng::new(9);
            let which = [0usize, 2, 5, 3];
            for shape in BlockShape::thesis_space_on_grid(grid) {
                for _ in 0..4 {
                    let x = rng.below(((W - shape.width_px()) / grid + 1) as u32) as usize * grid;
                    let y = rng.below(((H - shape.height_px()) / grid + 1) as u32) as usize * grid;
                    let mut out = vec![7.0];
                    assert!(table.blocks(x, y, &shape, &which, &mut out));
                    let dims = shape.descriptor_len(bins);
                    assert_eq!(out.len(), 1 + which.len() * dims);
                    let mut want = vec![0.0f32; dims];
                    for (r, &k) in which.iter().enumerate() {
                        hists[k].block(x, y, &shape, &mut want).unwrap();
                        for (a, b) in out[1 + r * dims..][..dims].iter().zip(&want) {
                            assert!((a - b).abs() < 1e-5, "{shape:?} at ({x}, {y}): {a} vs {b}");
                        }
                    }
                }
            }
            // Outside the window, or off the grid: nothing is written.
            let shape = BlockShape::thesis_space_on_grid(grid).next().unwrap();
            let mut out = Vec::new();
            assert!(!table.blocks(W - shape.width_px() + grid, 0, &shape, &which, &mut out));
            assert!(!table.blocks(0, H - shape.height_px() + grid, &shape, &which, &mut out));
            if grid > 1 {
                assert!(!table.blocks(1, 0, &shape, &which, &mut out));
            }
            assert!(out.is_empty());
        }
    }

    #[test]
    fn bad_options_and_one_sided_branches_are_errors() {
        let c = crops(5, 2);
        let children = vec![vec![], vec![], vec![0, 1]];
        let classes = vec![vec![0], vec![1], vec![0, 1]];
        let tree = TreeView { children: &children, classes: &classes };
        for bad in [
            RejectorOptions { candidates: 0, ..RejectorOptions::default() },
            RejectorOptions { keep: 0, ..RejectorOptions::default() },
            RejectorOptions { proposal_floor: f32::NAN, ..RejectorOptions::default() },
        ] {
            assert!(matches!(select(&c, &tree, &bad, &|_, _| {}), Err(Error::InvalidOption { .. })));
        }
        // Only class 0 crops: the branches have no negatives (or no positives).
        let mut only = LabelledCrops::default();
        for i in (0..c.len()).filter(|&i| c.classes[i] == 0) {
            only.push(c.crop(i), 0);
        }
        let options = RejectorOptions { candidates: 5, keep: 2, ..RejectorOptions::default() };
        assert!(select(&only, &tree, &options, &|_, _| {}).is_err());
        // A crop of a class the tree does not have.
        let mut stray = c.clone();
        stray.push(c.crop(0), 7);
        assert!(select(&stray, &tree, &options, &|_, _| {}).is_err());
    }
}
