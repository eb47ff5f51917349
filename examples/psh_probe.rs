//! Parameter-sensitive hashing settings on the classifier's crops and dense HOG features, the
//! measurement behind `PshOptions::default()` (see `src/train/psh.rs`).
//!
//! ```text
//! cargo run --release --features train --example psh_probe -- [--cache FILE] [--exact N] TABLESxBITS[xPROBES[xTHRESHOLDS[xK]]]...
//! ```
//!
//! Needs `../shared/data`. Builds the crops of `eval classes` (48 renders per class, 8 x 8
//! classes), their dense HOG features (grids 4x4 + 5x5 + 7x12; cached in FILE if given, about
//! 350 MB), then for every setting trains PSH and prints its time, the held-out exact /
//! neighbour / view rates, how often no crop was found, and the mean crops found per query.

use cascade_pose::gradient::{Binning, BinningOptions};
use cascade_pose::train::baselines::{feature_matrix, DenseGrid};
use cascade_pose::train::cascades::{class_set, score, ClassSet, Group};
use cascade_pose::train::classes::TorusGrid;
use cascade_pose::train::dataset::{self, DataOptions, DataSources};
use cascade_pose::train::datasets::Split;
use cascade_pose::train::psh::{Psh, PshOptions};
use std::path::PathBuf;
use std::time::Instant;

/// Features row after row, and the class of each row.
type Matrix = (Vec<f32>, Vec<usize>);

/// The classifier's rendered people per data set class (`RENDERS_PER_CLASS` of the binary).
const RENDERS_PER_CLASS: usize = 48;

fn write(path: &PathBuf, mats: &[Matrix]) -> std::io::Result<()> {
    let mut bytes = Vec::new();
    for (x, y) in mats {
        bytes.extend((x.len() as u64).to_le_bytes());
        bytes.extend(x.iter().flat_map(|v| v.to_le_bytes()));
        bytes.extend((y.len() as u64).to_le_bytes());
        bytes.extend(y.iter().flat_map(|v| (*v as u64).to_le_bytes()));
    }
    std::fs::write(path, bytes)
}

fn read(path: &PathBuf, count: usize) -> Option<Vec<Matrix>> {
    let bytes = std::fs::read(path).ok()?;
    let mut at = 0usize;
    let mut take = |n: usize| -> Option<&[u8]> {
        let s = bytes.get(at..at + n)?;
        at += n;
        Some(s)
    };
    let mut out = Vec::new();
    for _ in 0..count {
        let n = u64::from_le_bytes(take(8)?.try_into().ok()?) as usize;
        let x = take(n * 4)?.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let m = u64::from_le_bytes(take(8)?.try_into().ok()?) as usize;
        let y = take(m * 8)?.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])) as usize);
        out.push((x, y.collect()));
    }
    Some(out)
}

fn main() -> Result<(), String> {
    let mut cache: Option<PathBuf> = None;
    let mut exact = 0usize;
    let mut settings: Vec<PshOptions> = Vec::new();
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        if a == "--cache" {
            cache = it.next().map(PathBuf::from);
            continue;
        }
        if a == "--exact" {
            exact = it.next().and_then(|n| n.parse().ok()).unwrap_or(0);
            continue;
        }
        let v: Vec<usize> = a
            .split('x')
            .map(|p| p.parse().map_err(|_| format!("not TxB[xP[xT[xK]]]: {a}")))
            .collect::<Result<_, _>>()?;
        let (tables, bits) = (v.first().copied().unwrap_or(0), v.get(1).copied().unwrap_or(0));
        let mut o = PshOptions { tables, bits, ..PshOptions::default() };
        if let Some(&p) = v.get(2) {
            o.probes = p;
        }
        if let Some(&t) = v.get(3) {
            o.thresholds = t;
        }
        if let Some(&k) = v.get(4) {
            o.neighbours = k;
        }
        settings.push(o);
    }
    let grid = TorusGrid::thesis_mobo();
    let binning = Binning::from_options(&BinningOptions::default()).map_err(|e| e.to_string())?;
    let names = ["rendered", "real-tud"];
    let build = || -> Result<(Vec<Matrix>, Vec<ClassSet>), String> {
        let options = DataOptions { renders_per_class: RENDERS_PER_CLASS, ..DataOptions::default() };
        let (sources, _) = DataSources::load(&PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")))
            .map_err(|e| e.to_string())?;
        let set = dataset::build(&sources, &options, &|_: &str, _, _| {}).map_err(|e| e.to_string())?;
        let sets = vec![
            class_set(&set, &grid, Split::Train, Group::All),
            class_set(&set, &grid, Split::Test, Group::Rendered),
            class_set(&set, &grid, Split::Test, Group::Real),
        ];
        let mut mats = Vec::new();
        for s in &sets {
            let (x, _) = feature_matrix(s, &binning, &DenseGrid::THESIS).map_err(|e| e.to_string())?;
            mats.push((x, s.crops.classes.clone()));
        }
        Ok((mats, sets))
    };
    // The sets are needed for scoring (truth), so they are rebuilt unless only features are cached;
    // the cache holds the features and the labels, and score() needs only the classes.
    let (mats, sets) = match cache.as_ref().and_then(|p| read(p, 3)) {
        Some(m) => {
            let sets = m.iter().map(|(_, y)| labels_only(y)).collect();
            (m, sets)
        }
        None => {
            let (m, s) = build()?;
            if let Some(p) = &cache {
                write(p, &m).map_err(|e| e.to_string())?;
            }
            (m, s)
        }
    };
    let dims = DenseGrid::THESIS.iter().map(|g| g.dims(binning.bins())).sum::<usize>();
    let (train_x, train_y) = &mats[0];
    println!("{} training crops x {dims} features", train_y.len());
    println!(
        "{:<16} {:>7} {:<9} {:>8} {:>8} {:>6} {:>9} {:>8}",
        "setting", "train s", "set", "exact %", "neigh %", "view %", "none %", "found"
    );
    if exact > 0 {
        // The ceiling of any hashing scheme: the exact K nearest (L1) among all training crops,
        // for the first `exact` crops of each test set.
        for k in [1usize, 10, 30] {
            for (j, name) in names.iter().enumerate() {
                let (x, y) = &mats[j + 1];
                let n = exact.min(y.len());
                let mut right = 0usize;
                for i in 0..n {
                    let q = &x[i * dims..(i + 1) * dims];
                    let mut near: Vec<(f32, usize)> = train_x
                        .chunks_exact(dims)
                        .enumerate()
                        .map(|(t, r)| (r.iter().zip(q).map(|(a, b)| (a - b).abs()).sum::<f32>(), t))
                        .collect();
                    near.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
                    let mut votes = vec![0u32; grid.len()];
                    for &(_, t) in &near[..k] {
                        votes[train_y[t]] += 1;
                    }
                    let best = (0..votes.len()).max_by(|&a, &b| votes[a].cmp(&votes[b]).then(b.cmp(&a)));
                    right += usize::from(best == Some(y[i]));
                }
                println!("exact {k}-NN, first {n} {name} crops: {:.1} % exact", 100.0 * right as f32 / n.max(1) as f32);
            }
        }
    }
    for o in &settings {
        let t = Instant::now();
        let psh = Psh::train(train_x, dims, train_y, grid.len(), o).map_err(|e| e.to_string())?;
        let s = t.elapsed().as_secs_f32();
        for (k, name) in names.iter().enumerate() {
            let (x, _) = &mats[k + 1];
            let mut found = 0usize;
            let m = score(&sets[k + 1], &grid, |i| {
                let q = &x[i * dims..(i + 1) * dims];
                found += psh.found(q);
                (psh.vote(q), None, 0)
            });
            println!(
                "{:<16} {:>7.1} {:<9} {:>8.1} {:>8.1} {:>6.1} {:>9.1} {:>8.0}",
                format!("{}x{}x{}x{}x{}", o.tables, o.bits, o.probes, o.thresholds, o.neighbours),
                s,
                name,
                100.0 * m.exact,
                100.0 * m.neighbour,
                100.0 * m.view,
                100.0 * m.no_vote,
                found as f32 / m.crops.max(1) as f32
            );
        }
    }
    Ok(())
}

/// A class set with only the classes, enough for [`score`] without poses.
fn labels_only(y: &[usize]) -> ClassSet {
    use cascade_pose::skeleton::JOINT_COUNT;
    use cascade_pose::train::cascades::Truth;
    let mut s = ClassSet::default();
    for &c in y {
        s.crops.classes.push(c);
        s.truth.push(Truth { class: c, joints: [[0.0; 2]; JOINT_COUNT], labelled: [false; JOINT_COUNT] });
        s.pose_3d.push(None);
    }
    s
}
