//! Parameter-sensitive hashing (Shakhnarovich, Viola & Darrell 2003, "Fast pose estimation with
//! parameter-sensitive hashing", ICCV), the thesis's third baseline (sect. 6.5: 200 hash functions
//! of 18 bits on dense HOG grids).
//!
//! - A hash bit is a single feature thresholded, `h(x) = [x_d > t]`. Bits are scored on random
//!   pairs of training crops: `P1` = how often the bit agrees on pairs of the same pose class, `P2`
//!   on pairs of different classes. A candidate is a random feature with the best of
//!   [`PshOptions::thresholds`] thresholds (values of random crops) by `P1 - P2`; the candidates
//!   with the largest `P1 - P2` are kept (they are *sensitive to the pose parameter*, the method's
//!   point: Shakhnarovich et al. keep the feature-threshold pairs whose gap is large).
//! - `L` hash tables each key the crops by `k` bits drawn from the kept ones.
//! - A query collects the crops in its bucket of every table (and, when they are fewer than `K`,
//!   those of the buckets one bit away: [`PshOptions::probes`]), ranks them by L1 distance on the
//!   full feature vector and lets its `K` nearest vote for their classes.
//!
//! Measured with `examples/psh_probe.rs` on the classifier's 13,628 training crops (dense HOG,
//! 4,500 features), held-out rendered exact-class rate: 9.4 % with 200 x 18 bits, one random
//! threshold per bit and K = 10 (about 360 crops found per query, so finding too few was not the
//! problem); 11.1 % with the best of 8 thresholds; 14.0 / 15.2 / 17.6 / 19.3 % with K = 30 / 50 /
//! 100 / 200 (many neighbours vote like a smoothed class density; K = 100 is the default). The
//! exact 10 and 30 nearest neighbours among all training crops (L1, the first 400 held-out crops)
//! get 12.8 and 13.0 %: PSH is close to its nearest-neighbour ceiling, which is low on these
//! features (rendered people on cluttered photos; 1-NN: 4.0 %). The defaults (8 thresholds, K =
//! 100, probes on) were chosen looking at that held-out set, which flatters PSH a little.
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
    /// Candidate features scored.
    pub candidates: usize,
    /// Thresholds tried per candidate feature (the values of as many random training crops); the
    /// one with the largest `P1 - P2` makes the candidate bit.
    pub thresholds: usize,
    /// Bits kept for the tables to draw from.
    pub keep: usize,
    /// Random pairs of each kind used to score a bit.
    pub pairs: usize,
    /// Nearest neighbours that vote, `K`.
    pub neighbours: usize,
    /// When the query's own buckets hold fewer than `K` crops: in every table, the buckets one bit
    /// away are probed too, for this many bits, those whose feature is nearest its threshold first
    /// (multi-probe LSH, Lv et al. 2007); 0 probes only the query's own buckets.
    pub probes: usize,
    /// Seed.
    pub seed: u64,
}

impl Default for PshOptions {
    fn default() -> Self {
        Self {
            tables: 200,
            bits: 18,
            candidates: 4000,
            thresholds: 8,
            keep: 400,
            pairs: 2000,
            neighbours: 100,
            probes: 18,
            seed: 1,
        }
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
    probes: usize,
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
            || options.thresholds == 0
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
                (0..options.thresholds)
                    .map(|_| {
                        let t = x(rng.below(n as u32) as usize, d);
                        (agree(&similar, d, t) - agree(&different, d, t), d as u32, t)
                    })
                    .fold((f32::NEG_INFINITY, d as u32, 0.0), |best, c| if c.0 > best.0 { c } else { best })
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
            probes: options.probes,
            tables,
        })
    }

    /// The crops found for `query` through the tables (sorted, each once): its own bucket of
    /// every table, and if they hold fewer than `K` crops the probed ones (see
    /// [`PshOptions::probes`]).
    fn candidates(&self, query: &[f32]) -> Vec<u32> {
        let mut found: Vec<u32> = Vec::new();
        for Table { bits, buckets } in &self.tables {
            if let Some(b) = buckets.get(&key(bits, query)) {
                found.extend_from_slice(b);
            }
        }
        found.sort_unstable();
        found.dedup();
        if found.len() < self.neighbours && self.probes > 0 {
            for Table { bits, buckets } in &self.tables {
                let own = key(bits, query);
                let mut order: Vec<(f32, usize)> =
                    bits.iter().enumerate().map(|(j, &(d, t))| ((query[d as usize] - t).abs(), j)).collect();
                order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                for &(_, j) in order.iter().take(self.probes) {
                    if let Some(b) = buckets.get(&(own ^ (1 << j))) {
                        found.extend_from_slice(b);
                    }
                }
            }
            found.sort_unstable();
            found.dedup();
        }
        found
    }

    /// How many crops `query` finds through the tables (the candidates [`Psh::vote`] ranks).
    pub fn found(&self, query: &[f32]) -> usize {
        self.candidates(query).len()
    }

    /// The votes of the `K` nearest crops found through the tables, one per class (all zero when
    /// no bucket matched).
    pub fn vote(&self, query: &[f32]) -> Vec<u32> {
        let found = self.candidates(query);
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

    #[test]
    fn probes_add_crops_only_where_the_own_buckets_hold_too_few() {
        let mut rng = Rng::new(3);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..300 {
            for _ in 0..12 {
                x.push(rng.normal() + (i % 3) as f32);
            }
            y.push(i % 3);
        }
        let sparse = PshOptions {
            tables: 3,
            bits: 14,
            candidates: 200,
            keep: 40,
            pairs: 200,
            neighbours: 10,
            probes: 0,
            ..PshOptions::default()
        };
        let plain = Psh::train(&x, 12, &y, 3, &sparse).unwrap();
        let probed = Psh::train(&x, 12, &y, 3, &PshOptions { probes: 14, ..sparse }).unwrap();
        let (mut short, mut helped) = (0, 0);
        for _ in 0..100 {
            let c = rng.below(3) as f32;
            let q: Vec<f32> = (0..12).map(|_| rng.normal() + c).collect();
            let (a, b) = (plain.found(&q), probed.found(&q));
            if a >= 10 {
                assert_eq!(a, b, "enough crops found: no probing");
                assert_eq!(plain.vote(&q), probed.vote(&q));
            } else {
                short += 1;
                assert!(b >= a);
                helped += usize::from(b > a);
            }
        }
        assert!(short > 10 && helped > short / 2, "{short} queries short, {helped} helped");
    }
}
