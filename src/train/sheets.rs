//! Pictures of a training set, to look at before training on it: per-class mean gradient maps with
//! the class's mean pose laid out as the unrolled torus (views down, phases across, like the thesis's
//! fig. 6.14), class coverage per source on the same layout, and random crops of every source with
//! their joints drawn (the person's left in orange, right in blue).

use crate::skeleton::{Joint, Pose2d, BONES, JOINT_COUNT};
use crate::train::classes::TorusGrid;
use crate::train::dataset::{Entry, Source, TrainingSet, CROP_BYTES};
use crate::train::rng::Rng;
use crate::window::{WINDOW_HEIGHT_PX as H, WINDOW_WIDTH_PX as W};
use image::{Rgb, RgbImage};

const LEFT: Rgb<u8> = Rgb([255, 150, 30]);
const RIGHT: Rgb<u8> = Rgb([40, 150, 255]);
const CENTRE: Rgb<u8> = Rgb([90, 230, 90]);

fn colour_of(a: Joint, b: Joint) -> Rgb<u8> {
    let side = |j: Joint| {
        let n = j.name();
        if n.starts_with("left") {
            1
        } else if n.starts_with("right") {
            2
        } else {
            0
        }
    };
    match (side(a), side(b)) {
        (1, 1) | (1, 0) | (0, 1) => LEFT,
        (2, 2) | (2, 0) | (0, 2) => RIGHT,
        _ => CENTRE,
    }
}

/// Draws a line from `a` to `b` (pixels, offset by `origin`), clipped to the image.
pub(crate) fn line(img: &mut RgbImage, origin: [i64; 2], a: [f32; 2], b: [f32; 2], colour: Rgb<u8>) {
    let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).max(1);
    for s in 0..=steps {
        let t = s as f32 / steps as f32;
        let x = origin[0] + (a[0] + (b[0] - a[0]) * t).round() as i64;
        let y = origin[1] + (a[1] + (b[1] - a[1]) * t).round() as i64;
        if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
            img.put_pixel(x as u32, y as u32, colour);
        }
    }
}

/// Draws the skeleton of `joints` (bones between labelled joints, a dot on every labelled joint).
pub fn draw_pose(img: &mut RgbImage, origin: [i64; 2], joints: &Pose2d, labelled: &[bool; JOINT_COUNT]) {
    for (a, b) in BONES {
        if labelled[a.index()] && labelled[b.index()] {
            line(img, origin, joints[a.index()], joints[b.index()], colour_of(a, b));
        }
    }
    for j in Joint::ALL {
        if labelled[j.index()] {
            let c = colour_of(j, j);
            let p = joints[j.index()];
            for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)] {
                line(img, origin, [p[0] + dx, p[1] + dy], [p[0] + dx, p[1] + dy], c);
            }
        }
    }
}

/// Copies a gray crop into `img` at `origin`.
pub(crate) fn blit_gray(img: &mut RgbImage, origin: [u32; 2], gray: &[u8]) {
    for y in 0..H {
        for x in 0..W {
            let v = gray[y * W + x];
            img.put_pixel(origin[0] + x as u32, origin[1] + y as u32, Rgb([v, v, v]));
        }
    }
}

/// Gradient magnitude of a gray crop (centred differences, edges replicated), in gray levels.
fn gradient_magnitude(gray: &[u8], out: &mut [f32]) {
    for y in 0..H {
        for x in 0..W {
            let g = |xx: usize, yy: usize| f32::from(gray[yy * W + xx]);
            let gx = g((x + 1).min(W - 1), y) - g(x.saturating_sub(1), y);
            let gy = g(x, (y + 1).min(H - 1)) - g(x, y.saturating_sub(1));
            out[y * W + x] = (gx * gx + gy * gy).sqrt();
        }
    }
}

/// The unrolled torus of classes: one tile per class (rows = views from θ = 0, columns = phases
/// from µ = 0), each the mean gradient magnitude of the class's entries from `source` (all sources
/// with a class if `None`), scaled to its own maximum, with the mean pose drawn over it. Empty
/// classes stay black.
pub fn class_sheet(set: &TrainingSet, grid: &TorusGrid, source: Option<Source>) -> RgbImage {
    let mut img = RgbImage::new((grid.phases() * (W + 2)) as u32, (grid.views() * (H + 2)) as u32);
    let mut pixels = vec![0u8; CROP_BYTES];
    let mut grad = vec![0.0f32; CROP_BYTES];
    for class in 0..grid.len() {
        let members: Vec<&Entry> =
            set.entries.iter().filter(|e| e.class == Some(class) && source.is_none_or(|s| s == e.source)).collect();
        if members.is_empty() {
            continue;
        }
        let mut sum = vec![0.0f32; CROP_BYTES];
        let mut joint_sum = [[0.0f32; 3]; JOINT_COUNT];
        for e in &members {
            set.pixels(e, &mut pixels);
            gradient_magnitude(&pixels, &mut grad);
            sum.iter_mut().zip(&grad).for_each(|(s, g)| *s += g);
            for ((sum, joint), &v) in joint_sum.iter_mut().zip(&e.joints).zip(&e.visibility) {
                if v > 0 {
                    sum[0] += joint[0];
                    sum[1] += joint[1];
                    sum[2] += 1.0;
                }
            }
        }
        let max = sum.iter().fold(0.0f32, |m, &v| m.max(v)).max(1e-6);
        let gray: Vec<u8> = sum.iter().map(|v| (255.0 * (v / max).sqrt()) as u8).collect();
        let (view, phase) = (class / grid.phases(), class % grid.phases());
        let origin = [(phase * (W + 2)) as u32, (view * (H + 2)) as u32];
        blit_gray(&mut img, origin, &gray);
        let mean: Pose2d = joint_sum.map(|[x, y, n]| if n > 0.0 { [x / n, y / n] } else { [0.0, 0.0] });
        let labelled = joint_sum.map(|[_, _, n]| n > 0.0);
        draw_pose(&mut img, [i64::from(origin[0]), i64::from(origin[1])], &mean, &labelled);
    }
    img
}

/// The log-likelihood-ratio map of every torus class against all classes (sect. 6.2.1, one
/// orientation channel, τ = [`crate::train::llr::DEFAULT_TAU`]) on the unrolled torus: bright where
/// the class has edges the others lack, which is where its HOG blocks will be sampled. Computed
/// from the entries of `source`; classes without one stay black.
pub fn llr_sheet(set: &TrainingSet, grid: &TorusGrid, source: Source) -> RgbImage {
    use crate::train::llr::{ClassEdges, LlrMap, DEFAULT_TAU};
    let mut img = RgbImage::new((grid.phases() * (W + 2)) as u32, (grid.views() * (H + 2)) as u32);
    let Ok(edges) = ClassEdges::from_set(set, grid.len(), 1, |e| if e.source == source { e.class } else { None })
    else {
        return img;
    };
    let everyone: Vec<usize> = (0..grid.len()).collect();
    let Some(p_all) = edges.probability(&everyone, DEFAULT_TAU) else { return img };
    for class in 0..grid.len() {
        let Some(p) = edges.probability(&[class], DEFAULT_TAU) else { continue };
        let Ok(map) = LlrMap::new(&p, &p_all) else { continue };
        let (view, phase) = (class / grid.phases(), class % grid.phases());
        blit_gray(&mut img, [(phase * (W + 2)) as u32, (view * (H + 2)) as u32], &map.to_gray());
    }
    img
}

/// Class counts per source on the unrolled torus: one panel per source that has classes, each
/// cell's brightness the square root of its count over the panel's largest count; cells with no
/// entry are dark red, so gaps stand out. Panels are side by side in the order of `sources`.
pub fn coverage_sheet(set: &TrainingSet, grid: &TorusGrid, sources: &[Source]) -> RgbImage {
    const CELL: usize = 12;
    let pw = grid.phases() * CELL;
    let mut img =
        RgbImage::from_pixel((sources.len() * (pw + CELL)) as u32, (grid.views() * CELL) as u32, Rgb([20, 20, 20]));
    for (k, &source) in sources.iter().enumerate() {
        let mut counts = vec![0usize; grid.len()];
        for e in set.entries.iter().filter(|e| e.source == source) {
            if let Some(c) = e.class {
                counts[c] += 1;
            }
        }
        let max = counts.iter().copied().max().unwrap_or(0).max(1) as f32;
        for (class, &n) in counts.iter().enumerate() {
            let colour = if n == 0 {
                Rgb([90, 0, 0])
            } else {
                let v = (255.0 * (n as f32 / max).sqrt()) as u8;
                Rgb([v, v, v])
            };
            let (view, phase) = (class / grid.phases(), class % grid.phases());
            for y in 0..CELL - 1 {
                for x in 0..CELL - 1 {
                    img.put_pixel((k * (pw + CELL) + phase * CELL + x) as u32, (view * CELL + y) as u32, colour);
                }
            }
        }
    }
    img
}

/// `count` random entries of `source` (`cols` per row) with their joints drawn.
pub fn sample_sheet(set: &TrainingSet, source: Source, count: usize, cols: usize, rng: &mut Rng) -> Option<RgbImage> {
    let of: Vec<&Entry> = set.entries.iter().filter(|e| e.source == source).collect();
    if of.is_empty() || cols == 0 {
        return None;
    }
    let count = count.min(of.len());
    let rows = count.div_ceil(cols);
    let mut img = RgbImage::new((cols * (W + 2)) as u32, (rows * (H + 2)) as u32);
    let mut pixels = vec![0u8; CROP_BYTES];
    for k in 0..count {
        let e = of[rng.below(of.len() as u32) as usize];
        set.pixels(e, &mut pixels);
        let origin = [((k % cols) * (W + 2)) as u32, ((k / cols) * (H + 2)) as u32];
        blit_gray(&mut img, origin, &pixels);
        draw_pose(&mut img, [i64::from(origin[0]), i64::from(origin[1])], &e.joints, &e.visibility.map(|v| v > 0));
    }
    Some(img)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_are_drawn_in_side_colours() {
        let mut img = RgbImage::new(40, 40);
        let mut joints = [[0.0f32; 2]; JOINT_COUNT];
        joints[Joint::LeftHip.index()] = [5.0, 5.0];
        joints[Joint::LeftKnee.index()] = [5.0, 30.0];
        let mut labelled = [false; JOINT_COUNT];
        labelled[Joint::LeftHip.index()] = true;
        labelled[Joint::LeftKnee.index()] = true;
        draw_pose(&mut img, [0, 0], &joints, &labelled);
        assert_eq!(*img.get_pixel(5, 17), LEFT);
        assert_eq!(*img.get_pixel(20, 17), Rgb([0, 0, 0]));
        // Off-image points are clipped, not a panic.
        draw_pose(&mut img, [-100, 300], &joints, &labelled);
    }

    #[test]
    fn gradient_of_a_step_is_at_the_step() {
        let gray: Vec<u8> = (0..CROP_BYTES).map(|i| if i % W < 48 { 0 } else { 200 }).collect();
        let mut g = vec![0.0; CROP_BYTES];
        gradient_magnitude(&gray, &mut g);
        assert_eq!(g[10 * W + 47], 200.0);
        assert_eq!(g[10 * W + 48], 200.0);
        assert_eq!(g[10 * W + 20], 0.0);
    }
}
