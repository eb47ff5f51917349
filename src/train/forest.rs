//! A random forest classifier (Breiman 2001), the thesis's first baseline (sect. 6.5): bagged CART
//! trees on dense HOG features, each split the best Gini split over `m ≈ √D` features drawn at
//! random, trees grown until their leaves are pure (or too small to split); a tree votes for the
//! majority class of the leaf a crop reaches.
//!
//! Not shipped: it exists to be measured against the cascades on the same crops and features.

use crate::error::{Error, Result};
use crate::rng::Rng;

/// Options of [`Forest::train`].
#[derive(Debug, Clone, PartialEq)]
pub struct ForestOptions {
    /// Trees (the thesis: 1,000, where its accuracy had converged).
    pub trees: usize,
    /// Features tried per split; 0 means `round(√D)`.
    pub features_per_split: usize,
    /// A node with fewer crops than this becomes a leaf.
    pub min_split: usize,
    /// Deepest level grown.
    pub max_depth: usize,
    /// Seed.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
}

impl Default for ForestOptions {
    fn default() -> Self {
        Self { trees: 1000, features_per_split: 0, min_split: 2, max_depth: 40, seed: 1, threads: 2 }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Node {
    Split { feature: u32, threshold: f32, left: u32, right: u32 },
    Leaf { class: u32 },
}

/// A trained forest.
#[derive(Debug, Clone, PartialEq)]
pub struct Forest {
    dims: usize,
    classes: usize,
    trees: Vec<Vec<Node>>,
}

/// Features stored column by column, so that reading one feature over a node's crops walks
/// memory in order instead of striding across rows (a few times faster at 4,500 features).
struct Columns {
    columns: Vec<f32>,
    examples: usize,
    dims: usize,
}

impl Columns {
    fn new(rows: &[f32], dims: usize) -> Self {
        let examples = rows.len() / dims;
        let mut columns = vec![0.0f32; rows.len()];
        for (i, row) in rows.chunks_exact(dims).enumerate() {
            for (f, &v) in row.iter().enumerate() {
                columns[f * examples + i] = v;
            }
        }
        Self { columns, examples, dims }
    }

    fn get(&self, example: usize, feature: usize) -> f32 {
        self.columns[feature * self.examples + example]
    }

    fn column(&self, feature: usize) -> &[f32] {
        &self.columns[feature * self.examples..][..self.examples]
    }
}

impl Forest {
    /// Trains on `labels.len()` examples of `dims` features stored row after row.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for no examples, a length mismatch, a label at or above `classes`
    /// or zero trees or threads.
    pub fn train(
        features: &[f32],
        dims: usize,
        labels: &[usize],
        classes: usize,
        options: &ForestOptions,
    ) -> Result<Self> {
        let invalid =
            |name: &'static str, value: String, expected: &'static str| Error::InvalidOption { name, value, expected };
        if labels.is_empty() || dims == 0 || labels.len().checked_mul(dims) != Some(features.len()) {
            return Err(invalid("features", features.len().to_string(), "labels.len() * dims values, at least one"));
        }
        if let Some(&l) = labels.iter().find(|&&l| l >= classes) {
            return Err(invalid("label", l.to_string(), "a class below `classes`"));
        }
        if options.trees == 0 || options.threads == 0 {
            return Err(invalid("trees/threads", format!("{}/{}", options.trees, options.threads), "at least 1"));
        }
        let m = if options.features_per_split == 0 {
            ((dims as f32).sqrt().round() as usize).max(1)
        } else {
            options.features_per_split.min(dims)
        };
        let cols = Columns::new(features, dims);
        let mut root = Rng::new(options.seed);
        let seeds: Vec<Rng> = (0..options.trees).map(|t| root.fork(t as u64)).collect();
        let chunk = seeds.len().div_ceil(options.threads);
        let trees: Vec<Vec<Node>> = std::thread::scope(|s| {
            let handles: Vec<_> = seeds
                .chunks(chunk)
                .map(|part| {
                    let cols = &cols;
                    s.spawn(move || {
                        part.iter().map(|rng| grow(cols, labels, classes, m, options, rng.clone())).collect::<Vec<_>>()
                    })
                })
                .collect();
            handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
        });
        Ok(Self { dims, classes, trees })
    }

    /// Number of trees.
    pub fn len(&self) -> usize {
        self.trees.len()
    }

    /// Whether the forest has no tree.
    pub fn is_empty(&self) -> bool {
        self.trees.is_empty()
    }

    /// The votes of the first `trees` trees for one example, added to `votes` (one per class).
    pub fn vote(&self, x: &[f32], trees: usize, votes: &mut [u32]) {
        debug_assert!(x.len() >= self.dims && votes.len() >= self.classes);
        for tree in self.trees.iter().take(trees) {
            let mut i = 0usize;
            loop {
                match tree[i] {
                    Node::Split { feature, threshold, left, right } => {
                        i = if x[feature as usize] <= threshold { left as usize } else { right as usize };
                    }
                    Node::Leaf { class } => {
                        votes[class as usize] += 1;
                        break;
                    }
                }
            }
        }
    }
}

/// Grows one tree on a bootstrap sample.
fn grow(
    cols: &Columns,
    labels: &[usize],
    classes: usize,
    m: usize,
    options: &ForestOptions,
    mut rng: Rng,
) -> Vec<Node> {
    let n = labels.len();
    let mut sample: Vec<usize> = (0..n).map(|_| rng.below(n as u32) as usize).collect();
    let mut nodes = vec![Node::Leaf { class: 0 }];
    // (node index, range of `sample`, depth)
    let mut stack = vec![(0usize, 0usize, n, 0usize)];
    let mut pairs: Vec<(f32, usize)> = Vec::with_capacity(n);
    let mut counts = vec![0u32; classes];
    let mut left = vec![0u32; classes];
    while let Some((at, lo, hi, depth)) = stack.pop() {
        counts.fill(0);
        for &i in &sample[lo..hi] {
            counts[labels[i]] += 1;
        }
        let majority = (0..classes).max_by_key(|&c| (counts[c], std::cmp::Reverse(c))).unwrap_or(0);
        let size = hi - lo;
        if size < options.min_split || depth >= options.max_depth || counts[majority] as usize == size {
            nodes[at] = Node::Leaf { class: majority as u32 };
            continue;
        }
        // Gini impurity of a split is minimised by maximising Σ l_c²/|L| + Σ r_c²/|R|.
        let total_sq: f64 = counts.iter().map(|&c| f64::from(c) * f64::from(c)).sum();
        let mut best: Option<(f64, usize, f32)> = None;
        for _ in 0..m {
            let f = rng.below(cols.dims as u32) as usize;
            let column = cols.column(f);
            pairs.clear();
            pairs.extend(sample[lo..hi].iter().map(|&i| (column[i], labels[i])));
            pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            left.fill(0);
            let (mut l_sq, mut r_sq) = (0.0f64, total_sq);
            for k in 0..size - 1 {
                let c = pairs[k].1;
                let (lc, rc) = (f64::from(left[c]), f64::from(counts[c] - left[c]));
                l_sq += 2.0 * lc + 1.0;
                r_sq -= 2.0 * rc - 1.0;
                left[c] += 1;
                if pairs[k].0 == pairs[k + 1].0 {
                    continue;
                }
                let nl = (k + 1) as f64;
                let score = l_sq / nl + r_sq / (size as f64 - nl);
                if best.is_none_or(|b| score > b.0) {
                    best = Some((score, f, 0.5 * (pairs[k].0 + pairs[k + 1].0)));
                }
            }
        }
        let Some((_, feature, threshold)) = best else {
            // Every feature tried is constant over the node.
            nodes[at] = Node::Leaf { class: majority as u32 };
            continue;
        };
        // Partition the node's sample in place.
        let part = &mut sample[lo..hi];
        let mut split = 0;
        for k in 0..part.len() {
            if cols.get(part[k], feature) <= threshold {
                part.swap(k, split);
                split += 1;
            }
        }
        let (l, r) = (nodes.len(), nodes.len() + 1);
        nodes.push(Node::Leaf { class: 0 });
        nodes.push(Node::Leaf { class: 0 });
        nodes[at] = Node::Split { feature: feature as u32, threshold, left: l as u32, right: r as u32 };
        stack.push((l, lo, lo + split, depth + 1));
        stack.push((r, lo + split, hi, depth + 1));
    }
    nodes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_forest_learns_an_axis_aligned_problem_and_is_reproducible() {
        // Class = which of 3 intervals feature 1 falls in; features 0 and 2 are noise.
        let mut rng = Rng::new(5);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for _ in 0..600 {
            let v = rng.next_f32();
            x.extend_from_slice(&[rng.next_f32(), v, rng.next_f32()]);
            y.push(((v * 3.0) as usize).min(2));
        }
        let options = ForestOptions { trees: 30, ..ForestOptions::default() };
        let f = Forest::train(&x, 3, &y, 3, &options).unwrap();
        assert_eq!(f.len(), 30);
        let mut right = 0;
        for k in 0..300 {
            let v = k as f32 / 300.0 + 0.001;
            let mut votes = [0u32; 3];
            f.vote(&[0.5, v, 0.5], 30, &mut votes);
            let best = (0..3).max_by_key(|&c| votes[c]).unwrap();
            right += usize::from(best == ((v * 3.0) as usize).min(2));
        }
        assert!(right > 285, "{right} of 300");
        let one = ForestOptions { threads: 1, ..options.clone() };
        assert_eq!(Forest::train(&x, 3, &y, 3, &one).unwrap(), f);
        assert!(Forest::train(&x, 3, &y, 2, &options).is_err());
        assert!(Forest::train(&x[..5], 3, &y, 3, &options).is_err());
    }
}
