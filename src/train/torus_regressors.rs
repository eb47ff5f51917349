//! Training the tracker's torus model (thesis sect. 5.2 and 5.4.1, [`crate::track::torus_model`]):
//! the mean walking cycle over mocap subjects, rendered from N_v level views, its silhouettes cut
//! into N_l corresponding contour landmarks (sect. 2.2.2), and one RVM regressor per view from the
//! torus point to the landmarks and 2D joints, plus one from the torus point to the oriented 3D pose.
//!
//! # What differs from the thesis, and why
//!
//! - **Silhouettes** come from our renderer (`crate::train::render`), the average body
//!   ([`BodyParams::average`]) posed in the mean cycle of the CMU walks, instead of MoBo's
//!   averaged silhouettes: averaging contours needs the correspondences we are building, while
//!   rendering the mean pose gives one clean silhouette per phase.
//! - **Orthographic training views**: a level orthographic camera images the vertical plane Π_v
//!   through the body's ground point without distortion, so the landmarks are stored directly in
//!   Π_v's metric plane coordinates (u, h) and the thesis's training homographies `H_{Φv←Π}` are
//!   the identity.
//! - **Landmarks** (sect. 2.2.2): the outer contour (Moore-neighbour tracing of the mask) is cut at
//!   three fixed points, the top of the head (FP1) and the two crossings of the line at a third of
//!   the height (FP2 on the left, FP3 on the right), and each run is resampled at equal arc
//!   length. The thesis's repository points are not needed: every contour here is one closed
//!   curve.
//! - **Kernel widths** are not given in the thesis: each regressor's σ is picked from a grid by the
//!   error on held-out phases (trained on the even phases, tested on the odd ones), then the
//!   regressor is refitted on every phase (the widest σ within 5 % of the best error: the same
//!   fit with fewer relevance vectors).

use crate::error::{Error, Result};
use crate::regress::RbfRegressor;
use crate::torus::{torus_point, wrap_angle};
use crate::track::torus_model::{TorusModel, ViewModel};
use crate::train::body::{Body, BodyParams};
use crate::train::mocap::Pose3d;
use crate::train::render::{framed_camera, Framing, Lens, Light, RenderOptions, Renderer};
use crate::train::rvm::{self, RvmOptions};
use std::f32::consts::TAU;

/// Settings of [`train`].
#[derive(Debug, Clone, PartialEq)]
pub struct TorusOptions {
    /// Training views N_v, at θ_v = 2π v / N_v (wrapped into [-π, π)).
    pub views: usize,
    /// Phases per cycle (the mean cycle is resampled to this many).
    pub phases: usize,
    /// Views the pose regressor is trained on (the 3D pose can be turned to any θ).
    pub pose_views: usize,
    /// Phases of the pose regressor's training points (the cycle resampled to this many).
    pub pose_phases: usize,
    /// Landmarks in the three runs: head to FP2 (left), FP2 to FP3 (the legs), FP3 to the head.
    pub runs: [usize; 3],
    /// Kernel widths σ tried for the silhouette regressors (torus units; the tube radius is 1).
    pub silhouette_sigmas: Vec<f32>,
    /// Kernel widths σ tried for the pose regressor.
    pub pose_sigmas: Vec<f32>,
    /// Body height in pixels in the renders (the landmark precision).
    pub render_height_px: usize,
}

impl Default for TorusOptions {
    fn default() -> Self {
        Self {
            views: 8,
            phases: 100,
            pose_views: 32,
            pose_phases: 26,
            runs: [20, 24, 20],
            silhouette_sigmas: vec![0.05, 0.07, 0.1, 0.15, 0.2],
            pose_sigmas: vec![0.3, 0.45, 0.7],
            render_height_px: 256,
        }
    }
}

/// What training measured for one regressor.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// What it maps to ("pose", "view θ=…").
    pub name: String,
    /// The σ picked.
    pub sigma: f32,
    /// Relevance vectors kept of the training points, in the final fit.
    pub relevant: usize,
    /// Training points of the final fit.
    pub points: usize,
    /// RMS error on the held-out phases at the σ picked, metres (landmarks: per point distance).
    pub held_out_rms_m: f32,
    /// For the pose only: RMS joint error at the views half-way between training views, metres.
    pub between_views_rms_m: Option<f32>,
}

fn invalid(name: &'static str, value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name, value, expected }
}

/// The 8-neighbour offsets in clockwise order on screen (y down), starting east.
const RING: [(i64, i64); 8] = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];

/// The outer boundary of the mask's region that holds its topmost pixel, as pixel centres
/// (x + ½, y + ½), starting at the middle of the top row and running anticlockwise on screen (down
/// the left side first). Moore-neighbour tracing; `None` for an empty mask.
pub fn trace_contour(mask: &[u8], width: usize, height: usize) -> Option<Vec<[f32; 2]>> {
    let fg = |x: i64, y: i64| {
        x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height && mask[y as usize * width + x as usize] != 0
    };
    let start_index = mask.iter().position(|&m| m != 0)?;
    let start = ((start_index % width) as i64, (start_index / width) as i64);
    let mut contour = vec![start];
    // Came from the west (outside: the start is the first pixel in raster order).
    let mut p = start;
    let mut back = 4usize;
    let cap = 4 * width * height + 8;
    let mut second: Option<(i64, i64)> = None;
    for _ in 0..cap {
        let mut found = None;
        for k in 1..=8 {
            let d = (back + k) % 8;
            let q = (p.0 + RING[d].0, p.1 + RING[d].1);
            if fg(q.0, q.1) {
                found = Some(d);
                break;
            }
        }
        let Some(d) = found else {
            break; // a lone pixel
        };
        let q = (p.0 + RING[d].0, p.1 + RING[d].1);
        // The last background neighbour checked, seen from q.
        let prev = (p.0 + RING[(d + 7) % 8].0, p.1 + RING[(d + 7) % 8].1);
        let rel = (prev.0 - q.0, prev.1 - q.1);
        back = RING.iter().position(|&r| r == rel).unwrap_or(4);
        if p == start && second == Some(q) {
            break;
        }
        if second.is_none() {
            second = Some(q);
        }
        p = q;
        if p == start {
            continue;
        }
        contour.push(p);
    }
    // Clockwise on screen from the top-left: reverse for anticlockwise, then start at the middle
    // of the top row.
    contour.reverse();
    let top = contour.iter().map(|p| p.1).min()?;
    let row: Vec<usize> = (0..contour.len()).filter(|&i| contour[i].1 == top).collect();
    let (min_x, max_x) = row.iter().fold((i64::MAX, i64::MIN), |(a, b), &i| (a.min(contour[i].0), b.max(contour[i].0)));
    let mid = (min_x + max_x) as f32 / 2.0;
    let first = *row
        .iter()
        .min_by(|&&a, &&b| (contour[a].0 as f32 - mid).abs().total_cmp(&(contour[b].0 as f32 - mid).abs()))?;
    contour.rotate_left(first);
    Some(contour.iter().map(|&(x, y)| [x as f32 + 0.5, y as f32 + 0.5]).collect())
}

/// Cumulative arc length of the closed polyline `pts` (the last entry is the closing length).
fn arc_lengths(pts: &[[f32; 2]]) -> Vec<f32> {
    let mut s = vec![0.0; pts.len() + 1];
    for i in 0..pts.len() {
        let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
        s[i + 1] = s[i] + (b[0] - a[0]).hypot(b[1] - a[1]);
    }
    s
}

/// The point at arc length `t` (any real; wraps) of the closed polyline.
fn point_at(pts: &[[f32; 2]], cum: &[f32], t: f32) -> [f32; 2] {
    let total = cum[pts.len()];
    let t = t.rem_euclid(total);
    let i = cum.partition_point(|&c| c <= t).saturating_sub(1).min(pts.len() - 1);
    let seg = cum[i + 1] - cum[i];
    let f = if seg > 0.0 { (t - cum[i]) / seg } else { 0.0 };
    let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
}

/// The N_l landmarks of a closed contour in plane coordinates (u, h), starting at the head top and
/// running down the left side (decreasing u first): `runs[0]` from FP1 to FP2, `runs[1]` from FP2
/// to FP3, `runs[2]` from FP3 back to FP1, where FP2 and FP3 are the first and last crossings of
/// h = (top h) / 3.
///
/// # Errors
/// [`Error::InvalidOption`] for fewer than 8 contour points, or a contour that does not cross a
/// third of its height on both sides.
pub fn landmarks(contour: &[[f32; 2]], runs: [usize; 3]) -> Result<Vec<[f32; 2]>> {
    if contour.len() < 8 {
        return Err(invalid("contour", format!("{} points", contour.len()), "a silhouette contour of 8+ points"));
    }
    let top = contour.iter().fold(f32::NEG_INFINITY, |m, p| m.max(p[1]));
    let line = top / 3.0;
    let n = contour.len();
    let cum = arc_lengths(contour);
    // The arc length where segment i crosses the line, if it does in the given direction.
    let crossing = |i: usize, down: bool| {
        let (a, b) = (contour[i], contour[(i + 1) % n]);
        let crosses = if down { a[1] > line && b[1] <= line } else { a[1] <= line && b[1] > line };
        crosses.then(|| cum[i] + (a[1] - line) / (a[1] - b[1]) * (cum[i + 1] - cum[i]))
    };
    let fp2 = (0..n).find_map(|i| crossing(i, true));
    let fp3 = (0..n).rev().find_map(|i| crossing(i, false));
    let (Some(fp2), Some(fp3)) = (fp2, fp3) else {
        return Err(invalid("contour", "no crossing of a third of its height".into(), "a standing silhouette"));
    };
    if fp3 <= fp2 {
        return Err(invalid("contour", "FP3 before FP2".into(), "a contour that goes down on the left first"));
    }
    let total = cum[n];
    let mut out = Vec::with_capacity(runs.iter().sum());
    for (k, &(from, to)) in [(0.0, fp2), (fp2, fp3), (fp3, total)].iter().enumerate() {
        for j in 0..runs[k] {
            out.push(point_at(contour, &cum, from + (to - from) * j as f32 / runs[k] as f32));
        }
    }
    Ok(out)
}

/// The view angles θ_v = 2π v / N_v wrapped into [-π, π), increasing.
pub fn view_angles(views: usize) -> Vec<f32> {
    let mut a: Vec<f32> = (0..views).map(|v| wrap_angle(v as f32 * TAU / views as f32)).collect();
    a.sort_by(f32::total_cmp);
    a
}

/// The mean cycle resampled to `phases` samples, cyclically (linear between samples).
fn resample(cycle: &[Pose3d], phases: usize) -> Vec<Pose3d> {
    let n = cycle.len();
    (0..phases)
        .map(|k| {
            let t = k as f32 * n as f32 / phases as f32;
            let i = t.floor() as usize % n;
            let f = t - t.floor();
            let (a, b) = (&cycle[i], &cycle[(i + 1) % n]);
            std::array::from_fn(|j| std::array::from_fn(|d| a[j][d] + f * (b[j][d] - a[j][d])))
        })
        .collect()
}

/// One silhouette vector: (u, h) of every landmark, then of every joint.
fn silhouette(pose: &Pose3d, theta: f32, options: &TorusOptions, renderer: &mut Renderer) -> Result<Vec<f32>> {
    let h = options.render_height_px as f32;
    let framing = Framing { top_y: 0.125 * h, bottom_y: 1.125 * h, centre_x: 0.375 * h };
    let camera = framed_camera(pose, theta, 0.0, 10.0, Lens::Orthographic, &framing)?;
    let body = Body::new(pose, &BodyParams::average())?;
    let r = renderer.render(&body, &camera, &Light::standard());
    let contour = trace_contour(&r.mask, r.width, r.height)
        .ok_or_else(|| invalid("render", format!("θ {theta}: empty mask"), "a visible body"))?;
    // Pixels to plane coordinates: metres right of the body's vertical, metres above the ground.
    let px_per_m = (framing.bottom_y - framing.top_y) / crate::train::body::head_top(pose).z;
    let plane = |p: [f32; 2]| [(p[0] - framing.centre_x) / px_per_m, (framing.bottom_y - p[1]) / px_per_m];
    let contour: Vec<[f32; 2]> = contour.into_iter().map(plane).collect();
    let marks = landmarks(&contour, options.runs)?;
    let mut out: Vec<f32> = marks.iter().flatten().copied().collect();
    out.extend(r.joints.iter().flat_map(|&j| plane(j)));
    Ok(out)
}

/// The oriented pose at θ: turned about Z by -θ (see [`crate::track::torus_model`]), flattened.
fn oriented(pose: &Pose3d, theta: f32) -> Vec<f32> {
    let (s, c) = (-theta).sin_cos();
    let g = crate::train::render::ground_point(pose);
    pose.iter()
        .flat_map(|&[x, y, z]| {
            let (dx, dy) = (x - g.x, y - g.y);
            [c * dx - s * dy, s * dx + c * dy, z]
        })
        .collect()
}

/// Fits an RBF regressor with kernel width `sigma` on `inputs` → `targets` (one row each).
fn fit(inputs: &[[f32; 3]], targets: &[Vec<f32>], sigma: f32) -> Result<RbfRegressor> {
    let gamma = 1.0 / (2.0 * sigma * sigma);
    let n = inputs.len();
    let d = targets.first().map_or(0, Vec::len);
    let phi: Vec<f64> = inputs.iter().flat_map(|x| inputs.iter().map(move |c| kernel(gamma, *x, *c))).collect();
    let t: Vec<f64> = targets.iter().flatten().map(|&v| f64::from(v)).collect();
    // The targets are noiseless (a mean cycle, rendered): a noise floor of 0.1 % of their variance
    // (about 1 cm for poses and silhouettes) stops the RVM from keeping every training point to fit
    // below what the renders resolve (a pixel is 0.7 cm).
    let f = rvm::fit(&phi, n, &t, d, &RvmOptions { min_noise_fraction: 1e-3, ..RvmOptions::default() })?;
    let centres = f.relevant.iter().map(|&i| inputs[i]).collect();
    RbfRegressor::new(
        gamma,
        centres,
        f.bias.iter().map(|&v| v as f32).collect(),
        f.weights.iter().map(|&v| v as f32).collect(),
    )
}

fn kernel(gamma: f32, x: [f32; 3], c: [f32; 3]) -> f64 {
    let r2: f32 = (0..3).map(|k| (x[k] - c[k]).powi(2)).sum();
    f64::from((-gamma * r2).exp())
}

/// RMS over rows of the per-point distance between predicted and true (pairs of values: 2D points,
/// or triples: 3D points).
fn rms_points(r: &RbfRegressor, inputs: &[[f32; 3]], targets: &[Vec<f32>], dims: usize) -> Result<f32> {
    let mut out = vec![0.0; r.outputs()];
    let (mut sum, mut count) = (0.0f64, 0usize);
    for (x, t) in inputs.iter().zip(targets) {
        r.predict_into(*x, &mut out)?;
        for (p, q) in out.chunks_exact(dims).zip(t.chunks_exact(dims)) {
            sum += p.iter().zip(q).map(|(a, b)| f64::from(a - b).powi(2)).sum::<f64>();
            count += 1;
        }
    }
    Ok((sum / count.max(1) as f64).sqrt() as f32)
}

/// The widest σ whose held-out error is within 5 % of the best one's (wider kernels keep fewer
/// relevance vectors for the same fit), with its error.
fn parsimonious(tried: &[(f32, f32)]) -> Option<(f32, f32)> {
    let best = tried.iter().map(|t| t.1).fold(f32::INFINITY, f32::min);
    tried.iter().filter(|t| t.1 <= 1.05 * best).max_by(|a, b| a.0.total_cmp(&b.0)).copied()
}

/// Picks σ by the held-out error (even samples train, odd test), refits on all; returns the
/// regressor and (σ, held-out RMS).
fn select_and_fit(
    inputs: &[[f32; 3]],
    targets: &[Vec<f32>],
    sigmas: &[f32],
    dims: usize,
) -> Result<(RbfRegressor, f32, f32)> {
    let split = |keep: usize| -> (Vec<[f32; 3]>, Vec<Vec<f32>>) {
        inputs.iter().zip(targets).enumerate().filter(|(i, _)| i % 2 == keep).map(|(_, (x, t))| (*x, t.clone())).unzip()
    };
    let (train_x, train_t) = split(0);
    let (test_x, test_t) = split(1);
    let mut tried = Vec::with_capacity(sigmas.len());
    for &sigma in sigmas {
        let r = fit(&train_x, &train_t, sigma)?;
        tried.push((sigma, rms_points(&r, &test_x, &test_t, dims)?));
    }
    let best = parsimonious(&tried);
    let (sigma, err) = best.ok_or_else(|| invalid("sigmas", "none".into(), "at least one kernel width"))?;
    Ok((fit(inputs, targets, sigma)?, sigma, err))
}

/// Trains the torus model from the mean walking cycle (canonical poses with the head top as the
/// head joint, as `train data` builds it), reporting each regressor's fit.
///
/// # Errors
/// [`Error::InvalidOption`] for options out of range or a cycle of fewer than 4 poses; render and
/// fitting errors.
pub fn train(
    mean_cycle: &[Pose3d],
    options: &TorusOptions,
    progress: &mut dyn FnMut(&FitReport),
) -> Result<(TorusModel, Vec<FitReport>)> {
    let o = options;
    if mean_cycle.len() < 4 {
        return Err(invalid("mean cycle", format!("{} poses", mean_cycle.len()), "a cycle of 4+ poses"));
    }
    if !(1..=64).contains(&o.views) || !(1..=64).contains(&o.pose_views) || !(8..=1000).contains(&o.phases) {
        return Err(invalid("torus options", format!("{o:?}"), "1-64 views, 8-1000 phases"));
    }
    if !(8..=1000).contains(&o.pose_phases)
        || o.pose_phases % 2 != 0
        || o.phases % 2 != 0
        || o.runs.iter().any(|&r| r < 2)
        || !(64..=1024).contains(&o.render_height_px)
    {
        return Err(invalid("torus options", format!("{o:?}"), "an even phase count, runs of 2+, 64-1024 px"));
    }
    let cycle = resample(mean_cycle, o.phases);
    let h = o.render_height_px;
    let mut renderer = Renderer::new(RenderOptions { width: h * 3 / 4, height: h * 5 / 4, supersample: 2 })?;
    let mut reports = Vec::new();
    let mut views = Vec::new();
    for theta in view_angles(o.views) {
        let inputs: Vec<[f32; 3]> = (0..o.phases).map(|k| torus_point(k as f32 / o.phases as f32, theta)).collect();
        let targets =
            cycle.iter().map(|p| silhouette(p, theta, o, &mut renderer)).collect::<Result<Vec<Vec<f32>>>>()?;
        let (silhouette, sigma, err) = select_and_fit(&inputs, &targets, &o.silhouette_sigmas, 2)?;
        reports.push(FitReport {
            name: format!("view θ = {:+.0}°", theta.to_degrees()),
            sigma,
            relevant: silhouette.centres().len(),
            points: inputs.len(),
            held_out_rms_m: err,
            between_views_rms_m: None,
        });
        progress(&reports[reports.len() - 1]);
        views.push(ViewModel { theta_rad: theta, silhouette });
    }
    // The pose: every phase at every pose view, phase-major so that the even/odd split holds out
    // phases.
    let mut inputs = Vec::new();
    let mut targets = Vec::new();
    let angles = view_angles(o.pose_views);
    let pose_cycle = resample(mean_cycle, o.pose_phases);
    for (k, pose) in pose_cycle.iter().enumerate() {
        for &theta in &angles {
            inputs.push(torus_point(k as f32 / o.pose_phases as f32, theta));
            targets.push(oriented(pose, theta));
        }
    }
    // Split by phase: rows of odd phases are held out.
    let (pose, sigma, err) = {
        let per = angles.len();
        let pick = |keep: usize| -> (Vec<[f32; 3]>, Vec<Vec<f32>>) {
            inputs
                .iter()
                .zip(&targets)
                .enumerate()
                .filter(|(i, _)| (i / per) % 2 == keep)
                .map(|(_, (x, t))| (*x, t.clone()))
                .unzip()
        };
        let (tx, tt) = pick(0);
        let (vx, vt) = pick(1);
        let mut tried = Vec::with_capacity(o.pose_sigmas.len());
        for &s in &o.pose_sigmas {
            tried.push((s, rms_points(&fit(&tx, &tt, s)?, &vx, &vt, 3)?));
        }
        let best = parsimonious(&tried);
        let (s, e) = best.ok_or_else(|| invalid("pose sigmas", "none".into(), "at least one kernel width"))?;
        (fit(&inputs, &targets, s)?, s, e)
    };
    // Half-way between the pose views, every phase.
    let half = TAU / (2.0 * angles.len() as f32);
    let (bx, bt): (Vec<[f32; 3]>, Vec<Vec<f32>>) = cycle
        .iter()
        .enumerate()
        .flat_map(|(k, pose)| {
            angles.iter().map(move |&a| {
                let theta = wrap_angle(a + half);
                (torus_point(k as f32 / o.phases as f32, theta), oriented(pose, theta))
            })
        })
        .unzip();
    let between = rms_points(&pose, &bx, &bt, 3)?;
    reports.push(FitReport {
        name: "pose".into(),
        sigma,
        relevant: pose.centres().len(),
        points: inputs.len(),
        held_out_rms_m: err,
        between_views_rms_m: Some(between),
    });
    progress(&reports[reports.len() - 1]);
    let landmarks: usize = o.runs.iter().sum();
    let model = TorusModel::new(landmarks, (o.runs[0], o.runs[0] + o.runs[1]), pose, views)?;
    Ok((model, reports))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
                u8::from((x - cx).hypot(y - cy) <= r)
            })
            .collect()
    }

    #[test]
    fn a_disc_is_traced_anticlockwise_from_its_top() {
        let mask = disc(40, 40, 20.0, 20.0, 12.0);
        let c = trace_contour(&mask, 40, 40).unwrap();
        // Starts at the top, near the middle.
        assert!((c[0][0] - 20.0).abs() <= 1.0 && c[0][1] < 9.5, "{:?}", c[0]);
        // Every point on the rim, consecutive points 8-neighbours, each once.
        for w in c.windows(2) {
            assert!((w[0][0] - w[1][0]).abs() <= 1.0 && (w[0][1] - w[1][1]).abs() <= 1.0);
        }
        for p in &c {
            let r = (p[0] - 20.0).hypot(p[1] - 20.0);
            assert!((10.5..=12.5).contains(&r), "{p:?} at {r}");
        }
        let mut seen = c.clone();
        seen.sort_by(|a, b| a.partial_cmp(b).unwrap());
        seen.dedup();
        assert_eq!(seen.len(), c.len());
        // Anticlockwise on screen: the left side (x < 20) comes first.
        assert!(c[c.len() / 4][0] < 15.0, "{:?}", c[c.len() / 4]);
        // The shoelace area (y down: anticlockwise on screen is a negative sum) is about π r².
        let area: f32 = (0..c.len())
            .map(|i| {
                let (a, b) = (c[i], c[(i + 1) % c.len()]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f32>()
            / 2.0;
        assert!(area < 0.0 && (area.abs() - std::f32::consts::PI * 11.5 * 11.5).abs() < 40.0, "area {area}");
    }

    #[test]
    fn empty_and_lone_pixel_masks() {
        assert!(trace_contour(&[0; 16], 4, 4).is_none());
        let mut m = [0u8; 16];
        m[5] = 1;
        assert_eq!(trace_contour(&m, 4, 4).unwrap(), vec![[1.5, 1.5]]);
    }

    #[test]
    fn landmarks_of_a_rectangle_split_at_a_third() {
        // A 1 x 3 rectangle in plane coordinates, from the top middle anticlockwise (left first).
        let mut c = Vec::new();
        for i in 0..10 {
            c.push([-0.05 * i as f32, 3.0]);
        }
        for i in 0..60 {
            c.push([-0.5, 3.0 - 0.05 * i as f32]);
        }
        for i in 0..20 {
            c.push([-0.5 + 0.05 * i as f32, 0.0]);
        }
        for i in 0..60 {
            c.push([0.5, 0.05 * i as f32]);
        }
        for i in 0..10 {
            c.push([0.5 - 0.05 * i as f32, 3.0]);
        }
        let l = landmarks(&c, [5, 6, 5]).unwrap();
        assert_eq!(l.len(), 16);
        assert_eq!(l[0], [0.0, 3.0]);
        // FP2 at the left edge at h = 1, FP3 at the right edge at h = 1.
        assert!((l[5][0] + 0.5).abs() < 1e-4 && (l[5][1] - 1.0).abs() < 1e-4, "{:?}", l[5]);
        assert!((l[11][0] - 0.5).abs() < 1e-4 && (l[11][1] - 1.0).abs() < 1e-4, "{:?}", l[11]);
        // Equal spacing within the first run: 2.5 of arc (0.5 across, 2 down) in 5 steps.
        assert!((l[1][0] + 0.5).abs() < 1e-4 && (l[1][1] - 3.0).abs() < 1e-4, "{:?}", l[1]);
        assert!(landmarks(&c[..5], [5, 6, 5]).is_err());
    }

    #[test]
    fn view_angles_are_increasing_in_range() {
        let a = view_angles(8);
        assert_eq!(a.len(), 8);
        assert!((a[0] + std::f32::consts::PI).abs() < 1e-6);
        assert!(a.windows(2).all(|w| w[1] > w[0]));
    }

    /// On the synthetic walking cycle: silhouettes are traced and fitted, and the model predicts
    /// the training silhouettes and poses closely.
    #[test]
    fn a_small_model_fits_its_training_cycle() {
        let cycle: Vec<Pose3d> = (0..32).map(|k| crate::train::body::walking_pose(k as f32 / 32.0, 1.75)).collect();
        let options = TorusOptions {
            views: 4,
            pose_views: 4,
            pose_phases: 16,
            phases: 32,
            runs: [8, 10, 8],
            silhouette_sigmas: vec![0.3],
            pose_sigmas: vec![0.7],
            render_height_px: 96,
        };
        let (model, reports) = train(&cycle, &options, &mut |_| {}).unwrap();
        assert_eq!(model.views().len(), 4);
        assert_eq!(reports.len(), 5);
        for r in &reports {
            assert!(r.held_out_rms_m < 0.08, "{r:?}");
        }
        // The head-top landmark of every view is at about the stature, the feet near the ground.
        let mut s = vec![0.0; model.silhouette_len()];
        for v in 0..4 {
            model.silhouette_into(v, 0.25, &mut s).unwrap();
            assert!((s[1] - 1.75).abs() < 0.08, "view {v}: head top at {}", s[1]);
            let lowest = s[..2 * 26].chunks_exact(2).map(|p| p[1]).fold(f32::INFINITY, f32::min);
            assert!(lowest.abs() < 0.15, "view {v}: lowest landmark at {lowest}");
        }
    }
}
