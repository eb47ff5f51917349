//! Parameter-sensitive hashing (Shakhnarovich, Viola & Darrell 2003, "Fast pose estimation with
//! parameter-sensitive hashing", ICCV), the thesis's third baseline (sect. 6.5: 200 hash functions
//! of 18 bits on dense HOG grids).
//!
//! - A hash bit is a single feature thresholded, `h(x) = [x_d > t]`. Candidate bits (a random
//!   feature, the threshold at a random example's value) are scored on random pairs of training
//!   crops: `P1` = how often the bit agrees on pairs of the same pose class, `P2` on pairs of
//!   different classes; the bits with the largest `P1 - P2` are kept (they are *sensitive to the
//!   pose parameter*, the method's point).
//! - `L` hash tables each key the crops by `k` bits drawn from the kept ones.
//! - A query collects the crops in its bucket of every table, ranks them by L1 distance on the
//!   full feature vector and lets its `K` nearest vote for their classes.
//!
//! Not shipped: it exists to be measured against the cascades.

use crate::error::{Error, Result};
use crate::rng::Rng;
use std::collections::HashMap;

/// Options of [`Psh::train`].
#[derive(Debug, Clone, PartialEq)]
pub struct PshOptions {
    /// Hash tables `L` (the thesis: 200).
    pub tables: usize,
    /// Bits per table `k` (the thesis: 18).
    pub bits: usize,
    /// Candidate bits scored.
    pub candidates: usize,
    /// Bits kept for the tables to draw from.
    pub keep: usize,
    /// Random pairs of each kind used to score a bit.
    pub pairs: usize,
    /// Nearest neighbours that vote, `K`.
    pub neighbours: usize,
    /// Seed.
    pub seed: u64,
}

impl Default for PshOptions {
    fn default() -> Self {
        Self { tables: 200, bits: 18, candidates: 4000, keep: 400, pairs: 2000, neighbours: 10, seed: 1 }
    }
}

/// A trained PSH index.
#[derive(Debug, Clone)]
pub struct Psh {
    features: Vec<f32>,
    dims: usize,
    labels: Vec<usize>,
    classes: usize,
    neighbours: usize,
    tables: Vec<Table>,
}

/// One hash table: its bits as (feature, threshold), and the crops of each key.
#[derive(Debug, Clone)]
struct Table {
    bits: Vec<(u32, f32)>,
    buckets: HashMap<u32, Vec<u32>>,
}

impl Psh {
    /// Builds the index on `labels.len()` examples of `dims` features stored row after row.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for fewer than two examples, a length mismatch, a label at or
    /// above `classes`, or bits outside 1..=32 or zero tables, candidates or neighbours.
    pub fn train(
        features: &[f32],
        dims: usize,
        labels: &[usize],
        classes: usize,
        options: &PshOptions,
    ) -> Result<Self> {
        let invalid =
            |name: &'static str, value: String, expected: &'static str| Error::InvalidOption { name, value, expected };
        let n = labels.len();
        if n < 2 || dims == 0 || n.checked_mul(dims) != Some(features.len()) {
            return Err(invalid(
                "features",
                features.len().to_string(),
                "labels.len() * dims values, two examples or more",
            ));
        }
        if let Some(&l) = labels.iter().find(|&&l| l >= classes) {
            return Err(invalid("label", l.to_string(), "a class below `classes`"));
        }
        if !(1..=32).contains(&options.bits)
            || options.tables == 0
            || options.candidates == 0
            || options.keep == 0
            || options.neighbours == 0
            || options.pairs == 0
        {
            return Err(invalid("options", format!("{options:?}"), "1..=32 bits and positive counts"));
        }
        let mut rng = Rng::new(options.seed);
        let x = |i: usize, d: usize| features[i * dims + d];
        // Random pairs of the same class and of different classes.
        let mut by_class: Vec<Vec<usize>> = vec![Vec::new(); classes];
        for (i, &l) in labels.iter().enumerate() {
            by_class[l].push(i);
        }
        let populated: Vec<usize> = (0..classes).filter(|&c| by_class[c].len() >= 2).collect();
        let mut similar = Vec::with_capacity(options.pairs);
        let mut different = Vec::with_capacity(options.pairs);
        for _ in 0..options.pairs {
            if !populated.is_empty() {
                let c = *rng.pick(&populated);
                let (a, b) = (*rng.pick(&by_class[c]), *rng.pick(&by_class[c]));
                similar.push((a, b));
            }
            for _ in 0..20 {
                let (a, b) = (rng.below(n as u32) as usize, rng.below(n as u32) as usize);
                if labels[a] != labels[b] {
                    different.push((a, b));
                    break;
                }
            }
        }
        let agree = |pairs: &[(usize, usize)], d: usize, t: f32| {
            pairs.iter().filter(|&&(a, b)| (x(a, d) > t) == (x(b, d) > t)).count() as f32 / pairs.len().max(1) as f32
        };
        let mut scored: Vec<(f32, u32, f32)> = (0..options.candidates)
            .map(|_| {
                let d = rng.below(dims as u32) as usize;
                let t = x(rng.below(n as u32) as usize, d);
                (agree(&similar, d, t) - agree(&different, d, t), d as u32, t)
            })
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        scored.truncate(options.keep);
        let tables = (0..options.tables)
            .map(|_| {
                let bits: Vec<(u32, f32)> = (0..options.bits)
                    .map(|_| {
                        let &(_, d, t) = rng.pick(&scored);
                        (d, t)
                    })
                    .collect();
                let mut buckets: HashMap<u32, Vec<u32>> = HashMap::new();
                for i in 0..n {
                    buckets.entry(key(&bits, &features[i * dims..(i + 1) * dims])).or_default().push(i as u32);
                }
                Table { bits, buckets }
            })
            .collect();
        Ok(Self {
            features: features.to_vec(),
            dims,
            labels: labels.to_vec(),
            classes,
            neighbours: options.neighbours,
            tables,
        })
    }

    /// The votes of the `K` nearest crops found through the tables, one per class (all zero when
    /// no bucket matched).
    pub fn vote(&self, query: &[f32]) -> Vec<u32> {
        let mut found: Vec<u32> = Vec::new();
        for Table { bits, buckets } in &self.tables {
            if let Some(b) = buckets.get(&key(bits, query)) {
                found.extend_from_slice(b);
            }
        }
        found.sort_unstable();
        found.dedup();
        let mut near: Vec<(f32, usize)> = found
            .iter()
            .map(|&i| {
                let row = &self.features[i as usize * self.dims..][..self.dims];
                (row.iter().zip(query).map(|(a, b)| (a - b).abs()).sum::<f32>(), i as usize)
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut votes = vec![0u32; self.classes];
        for &(_, i) in near.iter().take(self.neighbours) {
            votes[self.labels[i]] += 1;
        }
        votes
    }
}

fn key(bits: &[(u32, f32)], x: &[f32]) -> u32 {
    bits.iter().enumerate().fold(0u32, |k, (j, &(d, t))| k | (u32::from(x[d as usize] > t) << j))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_duplicates_are_found_through_the_tables() {
        // Four classes, each a cluster around its own corner of a 16-dimensional cube.
        let mut rng = Rng::new(2);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..400 {
            let c = i % 4;
            for d in 0..16 {
                let centre = if (d / 4) == c { 1.0 } else { 0.0 };
                x.push(centre + 0.15 * rng.normal());
            }
            y.push(c);
        }
        let options =
            PshOptions { tables: 30, bits: 8, candidates: 300, keep: 60, pairs: 300, ..PshOptions::default() };
        let p = Psh::train(&x, 16, &y, 4, &options).unwrap();
        let mut right = 0;
        for c in 0..4 {
            let q: Vec<f32> = (0..16).map(|d| if d / 4 == c { 0.95 } else { 0.05 }).collect();
            let v = p.vote(&q);
            right += usize::from((0..4).max_by_key(|&k| v[k]) == Some(c) && v[c] > 0);
        }
        assert_eq!(right, 4);
        assert!(Psh::train(&x, 16, &y, 3, &options).is_err());
        assert!(Psh::train(&x, 16, &y, 4, &PshOptions { bits: 33, ..options }).is_err());
    }
}
