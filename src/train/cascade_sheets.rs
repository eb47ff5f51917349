//! Pictures of a trained cascades classifier (issue "classifier", item 8), written by
//! `cascade-pose train cascades --sheets DIR`:
//!
//! - `branches.png`: one row per inner node of the hierarchy (root first), one tile per branch:
//!   the branch's LLR map L(C_b, C_n) (white = the branch has more edges than its node) with the
//!   branch's 5 best rejector blocks over it, best in red, then orange, yellow, green, cyan (the
//!   thesis's fig. 6.6). `branches.txt` lists each tile's classes.
//! - `hierarchy.png`: the 8 x 8 (views x phases) torus of classes once per level, leaves at the
//!   top; each class coloured by the node it belongs to at that level (the thesis's fig. 6.5).
//!   Rows are views from θ = 0, columns phases from µ = 0.
//! - `convergence.png`: exact-class rate against the number of cascades n_c (log scale, 1 to the
//!   largest) for each n_h, one panel per evaluation set; the values are in `convergence.csv`.

use crate::error::{Error, Result};
use crate::train::cascades::{score, ClassSet, Trained};
use crate::train::classes::TorusGrid;
use crate::train::hierarchy::Hierarchy;
use crate::train::llr::{ClassEdges, LlrMap};
use crate::train::sheets::{blit_gray, line};
use crate::window::{WINDOW_HEIGHT_PX as H, WINDOW_WIDTH_PX as W};
use image::{Rgb, RgbImage};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const RANKS: [Rgb<u8>; 5] =
    [Rgb([255, 40, 40]), Rgb([255, 150, 0]), Rgb([255, 240, 0]), Rgb([60, 230, 60]), Rgb([0, 220, 255])];

fn rect(img: &mut RgbImage, origin: [i64; 2], x: usize, y: usize, w: usize, h: usize, c: Rgb<u8>) {
    let (x0, y0, x1, y1) = (x as f32, y as f32, (x + w - 1) as f32, (y + h - 1) as f32);
    line(img, origin, [x0, y0], [x1, y0], c);
    line(img, origin, [x1, y0], [x1, y1], c);
    line(img, origin, [x1, y1], [x0, y1], c);
    line(img, origin, [x0, y1], [x0, y0], c);
}

/// The branches sheet and its legend.
///
/// # Errors
/// The errors of [`ClassEdges::from_crops`].
pub fn branches_sheet(train: &ClassSet, trained: &Trained, tau: f32) -> Result<(RgbImage, String)> {
    let h = &trained.hierarchy;
    let edges = ClassEdges::from_crops(&train.crops, trained.model.classes().len(), 1)?;
    let mut inner: Vec<usize> = (0..h.nodes.len()).filter(|&n| !h.nodes[n].children.is_empty()).collect();
    inner.reverse();
    let cols = inner.iter().map(|&n| h.nodes[n].children.len()).max().unwrap_or(1);
    let mut img =
        RgbImage::from_pixel((cols * (W + 4)) as u32, (inner.len().max(1) * (H + 4)) as u32, Rgb([40, 40, 60]));
    let mut legend = String::from("row: node (its classes); tile: branch (its classes)\n");
    for (r, &node) in inner.iter().enumerate() {
        let _ = write!(legend, "row {r}: node {node} {:?}\n ", h.nodes[node].classes);
        let Some(p_node) = edges.probability(&h.nodes[node].classes, tau) else { continue };
        for (c, &child) in h.nodes[node].children.iter().enumerate() {
            let _ = write!(legend, " | {:?}", h.nodes[child].classes);
            let Some(p_b) = edges.probability(&h.nodes[child].classes, tau) else { continue };
            let map = LlrMap::new(&p_b, &p_node)?;
            let origin = [(c * (W + 4) + 2) as u32, (r * (H + 4) + 2) as u32];
            blit_gray(&mut img, origin, &map.to_gray());
            if let Some(pool) = trained.pools.iter().find(|p| p.node == child) {
                for (k, s) in pool.rejectors.iter().take(RANKS.len()).enumerate().rev() {
                    let rj = &s.rejector;
                    let o = [i64::from(origin[0]), i64::from(origin[1])];
                    rect(&mut img, o, rj.x, rj.y, rj.shape.width_px(), rj.shape.height_px(), RANKS[k]);
                }
            }
        }
        legend.push('\n');
    }
    Ok((img, legend))
}

/// The hierarchy drawn on the torus, one panel per level.
pub fn hierarchy_sheet(h: &Hierarchy, grid: &TorusGrid) -> RgbImage {
    let cell = 12u32;
    let (pw, ph) = (grid.phases() as u32 * cell, grid.views() as u32 * cell);
    // The ancestor of each class at each level: level 0 the leaf itself.
    let leaves = grid.len();
    let mut level_of = vec![0usize; h.nodes.len()];
    for n in leaves..h.nodes.len() {
        level_of[n] = h.nodes[n].children.iter().map(|&c| level_of[c] + 1).max().unwrap_or(1);
    }
    let levels = level_of.iter().copied().max().unwrap_or(0);
    let mut img = RgbImage::from_pixel(pw + 8, (levels as u32 + 1) * (ph + 8), Rgb([255, 255, 255]));
    for level in 0..=levels {
        for class in 0..leaves {
            // The highest node at or below this level containing the class.
            let node = (0..h.nodes.len())
                .filter(|&n| level_of[n] <= level && h.nodes[n].classes.contains(&class))
                .max_by_key(|&n| (level_of[n], n))
                .unwrap_or(class);
            let hue = (node as u32).wrapping_mul(2_654_435_761);
            let colour = Rgb([(hue >> 24) as u8 | 0x40, (hue >> 16) as u8 | 0x40, (hue >> 8) as u8 | 0x40]);
            let (v, p) = (grid.view_of(class) as u32, (class % grid.phases()) as u32);
            for dy in 1..cell {
                for dx in 1..cell {
                    img.put_pixel(4 + p * cell + dx, level as u32 * (ph + 8) + 4 + v * cell + dy, colour);
                }
            }
        }
    }
    img
}

/// Exact-class rate at each number of cascades: `(n_c, rate)` points.
pub type Curve = Vec<(usize, f32)>;

/// Exact-class rate as cascades are added, for each pool limit: `(n_h, curve)` on `set`.
///
/// # Errors
/// The errors of [`crate::cascade::Cascades::classify_more`].
pub fn convergence(
    trained: &Trained,
    set: &ClassSet,
    keeps: &[usize],
    counts: &[usize],
    seed: u64,
) -> Result<Vec<(usize, Curve)>> {
    use crate::cascade::{Ensemble, Scratch};
    use crate::rng::Rng;
    let model = &trained.model;
    let grid = TorusGrid::new(model.grid().0, model.grid().1)?;
    let hists = crate::train::cascades::integrals(set, &model.histogram());
    let most = counts.iter().copied().max().unwrap_or(1);
    let mut out = Vec::new();
    for &keep in keeps {
        let ensemble = Ensemble::draw(&model.pool_sizes(), most, keep, &mut Rng::new(seed));
        // votes[count index][crop]
        let mut votes: Vec<Vec<Vec<u32>>> = vec![Vec::with_capacity(set.truth.len()); counts.len()];
        let mut scratch = Scratch::default();
        for h in &hists {
            let mut done = 0;
            model.classify_with(&ensemble, h, 0, 0, 0, &mut scratch)?;
            for (k, &c) in counts.iter().enumerate() {
                let v = model.classify_more(&ensemble, h, (0, 0), done..c, &mut scratch)?;
                votes[k].push(v.to_vec());
                done = c;
            }
        }
        let curve = counts
            .iter()
            .zip(&votes)
            .map(|(&c, v)| (c, score(set, &grid, |i| (v[i].clone(), None, 0)).exact))
            .collect();
        out.push((keep, curve));
    }
    Ok(out)
}

/// Plots curves from [`convergence`], one panel per named set.
pub fn convergence_plot(curves: &[(String, Vec<(usize, Curve)>)]) -> RgbImage {
    let (pw, ph, m) = (320u32, 200u32, 20u32);
    let mut img = RgbImage::from_pixel((pw + 2 * m) * curves.len().max(1) as u32, ph + 2 * m, Rgb([255, 255, 255]));
    let colours =
        [Rgb([200, 30, 30]), Rgb([30, 120, 200]), Rgb([30, 160, 60]), Rgb([150, 60, 180]), Rgb([220, 140, 0])];
    for (panel, (_, set_curves)) in curves.iter().enumerate() {
        let ox = panel as u32 * (pw + 2 * m) + m;
        let o = [i64::from(ox), i64::from(m)];
        let grey = Rgb([190, 190, 190]);
        // Axes, and grid lines every 10 % and at each power of ten.
        for k in 0..=10 {
            let y = ph as f32 * (1.0 - k as f32 / 10.0);
            line(&mut img, o, [0.0, y], [pw as f32, y], if k == 0 { Rgb([0, 0, 0]) } else { grey });
        }
        let most = set_curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.0)).max().unwrap_or(1).max(2);
        let x_of = |n: usize| pw as f32 * (n.max(1) as f32).ln() / (most as f32).ln();
        let mut decade = 1;
        while decade <= most {
            line(&mut img, o, [x_of(decade), 0.0], [x_of(decade), ph as f32], grey);
            decade *= 10;
        }
        for (k, (_, curve)) in set_curves.iter().enumerate() {
            let c = colours[k % colours.len()];
            for w in curve.windows(2) {
                let a = [x_of(w[0].0), ph as f32 * (1.0 - w[0].1)];
                let b = [x_of(w[1].0), ph as f32 * (1.0 - w[1].1)];
                line(&mut img, o, a, b, c);
                line(&mut img, o, [a[0], a[1] + 1.0], [b[0], b[1] + 1.0], c);
            }
        }
    }
    img
}

/// Writes the three pictures (and their text) into `dir`; returns the paths.
///
/// # Errors
/// [`Error::ImageFile`] when a file cannot be written, and the errors above.
pub fn write(
    dir: &Path,
    train: &ClassSet,
    trained: &Trained,
    tests: &[(&str, &ClassSet)],
    tau: f32,
    seed: u64,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::ImageFile { file: dir.display().to_string(), reason: e.to_string() })?;
    let save = |img: &RgbImage, name: &str| -> Result<PathBuf> {
        let path = dir.join(name);
        img.save(&path).map_err(|e| Error::ImageFile { file: path.display().to_string(), reason: e.to_string() })?;
        Ok(path)
    };
    let text = |text: &str, name: &str| -> Result<PathBuf> {
        let path = dir.join(name);
        std::fs::write(&path, text)
            .map_err(|e| Error::ImageFile { file: path.display().to_string(), reason: e.to_string() })?;
        Ok(path)
    };
    let mut out = Vec::new();
    let (img, legend) = branches_sheet(train, trained, tau)?;
    out.push(save(&img, "branches.png")?);
    out.push(text(&legend, "branches.txt")?);
    let grid = TorusGrid::new(trained.model.grid().0, trained.model.grid().1)?;
    out.push(save(&hierarchy_sheet(&trained.hierarchy, &grid), "hierarchy.png")?);
    let largest = trained.model.pool_sizes().into_iter().max().unwrap_or(1);
    let keeps: Vec<usize> = [10, 50, 100, 400].into_iter().filter(|&k| k <= largest).collect();
    let counts = [1, 2, 3, 5, 10, 20, 30, 50, 100, 200, 300, 500, 1000];
    let mut curves = Vec::new();
    let mut csv = String::from("set,n_h,n_c,exact\n");
    for &(name, set) in tests.iter().filter(|(_, s)| !s.truth.is_empty()) {
        let c = convergence(trained, set, &keeps, &counts, seed)?;
        for (keep, curve) in &c {
            for (n, r) in curve {
                let _ = writeln!(csv, "{name},{keep},{n},{r:.4}");
            }
        }
        curves.push((name.to_string(), c));
    }
    out.push(save(&convergence_plot(&curves), "convergence.png")?);
    out.push(text(&csv, "convergence.csv")?);
    Ok(out)
}
