//! The shape of the class hierarchy (algorithm 6) on the rendered training crops, under the
//! thesis's rule and under fan-out caps, with and without smoothing the edge maps: the measurement
//! behind `HierarchyOptions::max_branches` (see `src/train/hierarchy.rs`).
//!
//! ```text
//! cargo run --release --features train --example hierarchy_probe [-- VIEWS PHASES [RENDERS_PER_CLASS]]
//! ```
//!
//! Needs `../shared/data`. For each variant it prints the levels, branches, the largest fan-out,
//! the first level's cluster sizes and how many of that level's classes share their cluster with
//! a torus neighbour ("coherence"), then the first level's pairs as (view, phase) for cap 2.

use cascade_pose::train::classes::TorusGrid;
use cascade_pose::train::dataset::{self, DataOptions, DataSources, Source};
use cascade_pose::train::datasets::Split;
use cascade_pose::train::hierarchy::{self, HierarchyOptions};
use cascade_pose::train::llr::{ClassEdges, LlrMap, DEFAULT_TAU};
use cascade_pose::window::{WINDOW_HEIGHT_PX as H, WINDOW_WIDTH_PX as W};
use std::path::PathBuf;

/// A separable box blur of radius `r` on every 96x160 plane of `p`.
fn blur(p: &mut [f32], r: usize) {
    if r == 0 {
        return;
    }
    for plane in p.chunks_exact_mut(W * H) {
        let src = plane.to_vec();
        let mut tmp = vec![0.0f32; W * H];
        for y in 0..H {
            for x in 0..W {
                let (a, b) = (x.saturating_sub(r), (x + r).min(W - 1));
                tmp[y * W + x] = (a..=b).map(|xx| src[y * W + xx]).sum::<f32>() / (b - a + 1) as f32;
            }
        }
        for y in 0..H {
            for x in 0..W {
                let (a, b) = (y.saturating_sub(r), (y + r).min(H - 1));
                plane[y * W + x] = (a..=b).map(|yy| tmp[yy * W + x]).sum::<f32>() / (b - a + 1) as f32;
            }
        }
    }
}

fn main() -> Result<(), String> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().map_err(|_| format!("not a number: {a}")))
        .collect::<Result<_, _>>()?;
    let (views, phases) = (args.first().copied().unwrap_or(12), args.get(1).copied().unwrap_or(16));
    let options = DataOptions {
        renders_per_class: args.get(2).copied().unwrap_or(16),
        grid: TorusGrid::new(views, phases).map_err(|e| e.to_string())?,
        ..DataOptions::default()
    };
    let (sources, _) = DataSources::load(&PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")))
        .map_err(|e| e.to_string())?;
    let set = dataset::build(&sources, &options, &|_: &str, _, _| {}).map_err(|e| e.to_string())?;
    let grid = options.grid;
    let edges = ClassEdges::from_set(&set, grid.len(), 1, |e| {
        (e.source == Source::Rendered && e.split == Split::Train).then_some(e.class).flatten()
    })
    .map_err(|e| e.to_string())?;
    let all: Vec<usize> = (0..grid.len()).collect();
    for radius in [0usize, 4] {
        let prob = |c: &[usize]| {
            let mut p = edges.probability(c, DEFAULT_TAU)?;
            blur(&mut p, radius);
            Some(p)
        };
        let p_all = prob(&all).ok_or("no crops")?;
        let llr = |c: &[usize]| LlrMap::new(&prob(c)?, &p_all).ok().map(|m| m.value);
        for cap in [None, Some(2), Some(3)] {
            let h = hierarchy::build(grid.len(), llr, &HierarchyOptions { threshold: None, max_branches: cap })
                .map_err(|e| e.to_string())?;
            let first: Vec<&hierarchy::Node> =
                h.nodes[grid.len()..].iter().filter(|n| n.children.iter().all(|&c| c < grid.len())).collect();
            let clustered: usize = first.iter().map(|n| n.classes.len()).sum();
            let coherent: usize = first
                .iter()
                .map(|n| {
                    n.classes.iter().filter(|&&c| grid.neighbours(c).iter().any(|x| n.classes.contains(x))).count()
                })
                .sum();
            let mut sizes: Vec<usize> = first.iter().map(|n| n.classes.len()).collect();
            sizes.sort_unstable_by(|a, b| b.cmp(a));
            sizes.truncate(8);
            let fan = h.nodes.iter().map(|n| n.children.len()).max().unwrap_or(0);
            println!(
                "blur {radius} cap {cap:?}: {} levels, {} branches, largest fan-out {fan}, first-level clusters {:?}..., coherence {:.2}",
                h.levels,
                h.branches().len(),
                sizes,
                coherent as f32 / clustered.max(1) as f32
            );
            if radius == 0 && cap == Some(2) {
                let pairs: Vec<Vec<(usize, usize)>> = first
                    .iter()
                    .take(12)
                    .map(|n| n.classes.iter().map(|&c| (grid.view_of(c), c % grid.phases())).collect())
                    .collect();
                println!("  first pairs as (view, phase): {pairs:?}");
            }
        }
    }
    Ok(())
}
