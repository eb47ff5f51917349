//! Sliding-window detection with the cascades (thesis sect. 7.2-7.3): every 96x160 window of every
//! pyramid level at a stride is classified, its saliency is the peak of its vote distribution
//! (eq. 7.1, as a fraction of the cascades), and people are the saliency peaks, refined by a local
//! search at half the stride and kept when they do not overlap a stronger one.
//!
//! - **Adaptive cascade filtering** (eqs. 7.4-7.5): each window is classified with the first
//!   `filter_cascades` cascades; only if one of them votes for a pose does the window get the rest.
//! - **On-line randomization** (eq. 7.3): with a seed, each window draws its own cascades from the
//!   pools (seeded by the window's level and position, so a frame's result is reproducible and does
//!   not depend on the scan order); without one, every window uses the stored ensemble.
//! - **Pose**: the window's vote-weighted mean 2D pose mapped back to the frame, θ and µ of the
//!   winning class.
//!
//! A detector only finds people if its cascades were trained with background windows among their
//! negatives (`train cascades --background N`); the pose-only cascades of ch. 6 vote on every
//! window.

use crate::cascade::{best_class, joint_spread, Cascades, Scratch};
use crate::error::{Error, Result};
use crate::hog::IntegralHistogram;
use crate::image::GrayImage;
use crate::pyramid::{Pyramid, PyramidOptions, PyramidSpec};
use crate::rng::Rng;
use crate::skeleton::{Pose2d, JOINT_COUNT};
use crate::verify::Verifier;
use crate::window::{BODY_BOTTOM_Y, BODY_CENTRE_X, BODY_HEIGHT_PX, BODY_TOP_Y, WINDOW_HEIGHT_PX, WINDOW_WIDTH_PX};

/// Options of [`Detector::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectOptions {
    /// Window stride in pixels of each pyramid level (8 by default: a window every 8 px at the
    /// person's scale).
    pub stride_px: usize,
    /// Ratio between pyramid levels, in (1, 2].
    pub scale_step: f32,
    /// Cascades a window gets (at most the stored ensemble's size unless `online_seed` is set).
    pub cascades: usize,
    /// Cascades tried first; a window none of them votes for is dropped (0: every window gets all).
    pub filter_cascades: usize,
    /// The least saliency (peak votes / cascades) of a detection, in (0, 1].
    pub min_score: f32,
    /// Detections overlapping a stronger one by more than this intersection over union are dropped.
    pub max_overlap: f32,
    /// The most people reported.
    pub max_people: usize,
    /// Draw each window's cascades on line from this seed (eq. 7.3), or use the stored ensemble.
    pub online_seed: Option<u64>,
    /// The height of the smallest person looked for, head top to ground, in frame pixels, in
    /// [32, 192]. 96 by default: the window's body at the frame's own scale; below 96 the frame is
    /// enlarged first (4 times the pixels at 48), above it shrunk (faster, small people missed).
    pub min_height_px: f32,
    /// Pixels of replicated border added around the frame before scanning, so that people whose
    /// window would reach past the frame's edge (a person filling a small photo) can be found.
    /// 0 by default: a border costs scanning a larger frame.
    pub border_px: usize,
}

impl Default for DetectOptions {
    fn default() -> Self {
        Self {
            stride_px: 8,
            scale_step: 1.2,
            cascades: 100,
            filter_cascades: 10,
            min_score: 0.2,
            max_overlap: 0.3,
            max_people: 16,
            online_seed: None,
            min_height_px: BODY_HEIGHT_PX,
            border_px: 0,
        }
    }
}

/// One person found.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The body box `[x1, y1, x2, y2]` in frame pixels: head top to ground, half the height wide.
    pub bbox: [f32; 4],
    /// Saliency: the winning class's votes over the cascades, in [0, 1].
    pub score: f32,
    /// The winning class.
    pub class: usize,
    /// Viewpoint θ of the winning class, radians.
    pub theta_rad: f32,
    /// Gait phase µ of the winning class.
    pub mu: f32,
    /// The vote-weighted mean 2D pose in frame pixels.
    pub joints: Pose2d,
    /// Per joint, a confidence in [0, 1]: the score times `exp(-(s / 8 px)²)`, where `s` is how
    /// far the voted classes disagree about the joint in window pixels ([`joint_spread`]): a joint
    /// all votes put in one place is as sure as the detection, one they scatter is not.
    pub joint_confidence: [f32; JOINT_COUNT],
    /// The vote-weighted mean 3D pose, metres, body-centred (Z up, facing +Y at θ = 0).
    pub joints_3d: crate::cascade::Pose3d,
    /// Pyramid level and window corner in that level's pixels.
    pub window: (usize, usize, usize),
}

/// Milliseconds of each stage of one frame, as [`Detector::detect_timed`] measured them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageMs {
    /// The frame with its border, and its scale pyramid.
    pub pyramid: f64,
    /// The integral histogram of every level.
    pub histograms: f64,
    /// The scan: every window classified, with the filter.
    pub cascades: f64,
    /// Refinement, suppression and the poses of the people kept.
    pub peaks: f64,
}

impl StageMs {
    /// The whole frame.
    pub fn total(&self) -> f64 {
        self.pyramid + self.histograms + self.cascades + self.peaks
    }
}

/// A scanned window that passed the score.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    score: f32,
    level: usize,
    x: usize,
    y: usize,
}

/// The detector: a model and the buffers of its scan, reused from frame to frame.
#[derive(Debug, Clone)]
pub struct Detector {
    model: Cascades,
    options: DetectOptions,
    pyramid: Pyramid,
    /// The frame with its border, when there is one.
    bordered: GrayImage,
    /// Width and height of the image the pyramid was built from (the frame, or `bordered`).
    base: (usize, usize),
    hists: Vec<IntegralHistogram>,
    scratch: Scratch,
    candidates: Vec<Candidate>,
    kept: Vec<Candidate>,
    votes: Vec<u32>,
    /// One block of the window verifier.
    verify_buf: Vec<f32>,
    /// Windows classified in the last frame, and of those how many got past the filter.
    pub windows: (usize, usize),
    /// Rejector evaluations (blocks read) in the last frame: the scan's and the refinement's.
    pub evaluations: usize,
    /// The votes of each detection of the last frame, one run of `classes` per detection, in the
    /// order of `out` ([`Detector::detection_votes`]).
    detection_votes: Vec<u32>,
    /// The last frame's saliency map, row-major, and its width and height in cells
    /// ([`Detector::saliency_map`]).
    saliency_cells: Vec<f32>,
    saliency_size: (usize, usize),
}

impl Detector {
    /// A detector for `model`.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] naming the first bad option: a stride of 0 or above 96, a scale
    /// step outside (1, 2], no cascades, more filter cascades than cascades, more cascades than
    /// the stored ensemble without `online_seed`, a score outside (0, 1], an overlap outside
    /// [0, 1], or no people.
    pub fn new(model: Cascades, options: &DetectOptions) -> Result<Self> {
        let invalid = |name: &'static str, value: String, expected: &'static str| {
            Err(Error::InvalidOption { name, value, expected })
        };
        let o = *options;
        let g = model.hist_grid_px();
        if o.stride_px == 0 || o.stride_px > WINDOW_WIDTH_PX || o.stride_px % g != 0 {
            return invalid(
                "stride_px",
                o.stride_px.to_string(),
                "1..=96 px, a multiple of the model's histogram grid",
            );
        }
        if o.cascades == 0 || (o.online_seed.is_none() && o.cascades > model.ensemble().len()) {
            return invalid(
                "cascades",
                o.cascades.to_string(),
                "1 up to the stored ensemble (or any with online_seed)",
            );
        }
        if o.filter_cascades > o.cascades {
            return invalid("filter_cascades", o.filter_cascades.to_string(), "at most `cascades`");
        }
        if !(o.min_score > 0.0 && o.min_score <= 1.0) {
            return invalid("min_score", o.min_score.to_string(), "a fraction of the votes in (0, 1]");
        }
        if !(0.0..=1.0).contains(&o.max_overlap) {
            return invalid("max_overlap", o.max_overlap.to_string(), "an intersection over union in [0, 1]");
        }
        if o.max_people == 0 {
            return invalid("max_people", "0".into(), "at least 1");
        }
        if !(32.0..=192.0).contains(&o.min_height_px) {
            return invalid(
                "min_height_px",
                o.min_height_px.to_string(),
                "32 to 192 px (twice to a third of the window's body)",
            );
        }
        if o.border_px > crate::image::MAX_FRAME_SIDE_PX {
            return invalid("border_px", o.border_px.to_string(), "at most 8192 px");
        }
        let spec = PyramidSpec::from_options(&PyramidOptions {
            scale_step: o.scale_step,
            min_width_px: WINDOW_WIDTH_PX,
            min_height_px: WINDOW_HEIGHT_PX,
            first_scale: o.min_height_px / BODY_HEIGHT_PX,
            ..PyramidOptions::default()
        })?;
        let model_classes = model.classes().len();
        Ok(Self {
            verify_buf: vec![0.0; Verifier::block_len(model.binning().bins())],
            model,
            options: o,
            pyramid: Pyramid::new(spec),
            bordered: GrayImage::default(),
            base: (0, 0),
            hists: Vec::new(),
            scratch: Scratch::default(),
            candidates: Vec::new(),
            kept: Vec::new(),
            votes: Vec::new(),
            windows: (0, 0),
            evaluations: 0,
            // Room for every person's votes, so that keeping them never allocates.
            detection_votes: Vec::with_capacity(o.max_people * model_classes),
            saliency_cells: Vec::new(),
            saliency_size: (0, 0),
        })
    }

    /// The model.
    pub fn model(&self) -> &Cascades {
        &self.model
    }

    /// The saliency of one window (0 when the filter drops it); its votes are left in
    /// `self.votes`.
    fn saliency(&mut self, level: usize, x: usize, y: usize) -> Result<f32> {
        let o = self.options;
        let hist = &self.hists[level];
        let classes = self.model.classes().len();
        self.votes.resize(classes, 0);
        let (first, rest) = (o.filter_cascades, o.cascades - o.filter_cascades);
        match o.online_seed {
            Some(seed) => {
                // One generator per window, from its place: independent of the scan order.
                let mut rng = Rng::new(seed ^ ((level as u64) << 48 | (y as u64) << 24 | x as u64));
                let n = if first > 0 { first } else { o.cascades };
                let v = self.model.classify_random(hist, (x, y), n, usize::MAX, &mut rng, &mut self.scratch)?;
                self.votes.copy_from_slice(v);
                self.evaluations += self.scratch.evaluated;
                if first > 0 {
                    if best_class(&self.votes).is_none() {
                        return Ok(0.0);
                    }
                    let v = self.model.classify_random(hist, (x, y), rest, usize::MAX, &mut rng, &mut self.scratch)?;
                    self.votes.iter_mut().zip(v).for_each(|(a, b)| *a += b);
                    self.evaluations += self.scratch.evaluated;
                }
            }
            None => {
                let ensemble = self.model.ensemble();
                let n = if first > 0 { first } else { o.cascades };
                let v = self.model.classify_with(ensemble, hist, x, y, n, &mut self.scratch)?;
                if first > 0 {
                    if best_class(v).is_none() {
                        self.votes.fill(0);
                        self.evaluations += self.scratch.evaluated;
                        return Ok(0.0);
                    }
                    let v = self.model.classify_more(ensemble, hist, (x, y), first..o.cascades, &mut self.scratch)?;
                    self.votes.copy_from_slice(v);
                } else {
                    self.votes.copy_from_slice(v);
                }
                // classify_more keeps counting from the first call.
                self.evaluations += self.scratch.evaluated;
            }
        }
        Ok(self.votes.iter().copied().max().unwrap_or(0) as f32 / o.cascades as f32)
    }

    /// Finds the people in `frame`, strongest first, written to `out` (cleared on success): the
    /// four stages (pyramid, histograms, cascades, peaks) in turn.
    ///
    /// # Errors
    /// Those of the pyramid stage (a frame shorter than `min_height_px`, or one that its
    /// border makes too large), which leave `out` and the detector as they were; classification
    /// errors (none for a valid detector). A frame that holds the smallest person but not the
    /// 96x160 window at any level gives no detection.
    ///
    /// # Allocations
    /// Only while the frame is larger than any before it; `out` keeps its capacity (give it room
    /// for `max_people`).
    pub fn detect(&mut self, frame: &GrayImage, out: &mut Vec<Detection>) -> Result<()> {
        self.detect_timed(frame, out, &mut || 0.0).map(|_| ())
    }

    /// As [`Detector::detect`], reading the clock `now_ms` (any monotonic milliseconds: the core
    /// has no clock of its own) between the stages, and returning what each took.
    ///
    /// # Errors
    /// As [`Detector::detect`].
    pub fn detect_timed(
        &mut self,
        frame: &GrayImage,
        out: &mut Vec<Detection>,
        now_ms: &mut impl FnMut() -> f64,
    ) -> Result<StageMs> {
        let t0 = now_ms();
        self.build_pyramid(frame)?;
        let t1 = now_ms();
        self.compute_histograms();
        let t2 = now_ms();
        self.scan()?;
        let t3 = now_ms();
        self.peaks(out)?;
        let t4 = now_ms();
        Ok(StageMs { pyramid: t1 - t0, histograms: t2 - t1, cascades: t3 - t2, peaks: t4 - t3 })
    }

    /// Stage 1: the frame (with its border) and its scale pyramid.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a frame shorter than `min_height_px` (no person sought fits in
    /// it), [`Error::FrameSize`] for a frame that its border makes larger than 8192 px a side.
    /// Either way the detector is left as it was.
    fn build_pyramid(&mut self, frame: &GrayImage) -> Result<()> {
        if (frame.height() as f32) < self.options.min_height_px {
            return Err(Error::InvalidOption {
                name: "min_height_px",
                value: format!("{} (the frame is {}x{})", self.options.min_height_px, frame.width(), frame.height()),
                expected: "at most the frame's height: the smallest person sought must fit in the frame",
            });
        }
        let b = self.options.border_px;
        let (bw, bh) = (frame.width() + 2 * b, frame.height() + 2 * b);
        crate::image::check_frame_size(bw, bh)?;
        self.candidates.clear();
        self.kept.clear();
        self.windows = (0, 0);
        if b == 0 {
            self.base = (frame.width(), frame.height());
            self.pyramid.build(frame);
            return Ok(());
        }
        let (w, h) = (bw, bh);
        self.bordered.resize(w, h)?;
        let (fw, fh) = (frame.width(), frame.height());
        let data = self.bordered.data_mut();
        for y in 0..h {
            let src = frame.row(y.saturating_sub(b).min(fh.saturating_sub(1)));
            let dst = &mut data[y * w..(y + 1) * w];
            if fw == 0 {
                dst.fill(0);
                continue;
            }
            dst[..b].fill(src[0]);
            dst[b..b + fw].copy_from_slice(src);
            dst[b + fw..].fill(src[fw - 1]);
        }
        self.base = (w, h);
        self.pyramid.build(&self.bordered);
        Ok(())
    }

    /// Stage 2: the integral histogram of every pyramid level.
    fn compute_histograms(&mut self) {
        let levels = self.pyramid.levels().len();
        while self.hists.len() < levels {
            self.hists.push(self.model.histogram());
        }
        for (h, level) in self.hists.iter_mut().zip(self.pyramid.levels()) {
            h.compute(level);
        }
    }

    /// Stage 3: every window of every level at the stride classified (with the filter); those
    /// scoring at least `min_score` become candidates.
    ///
    /// # Errors
    /// The errors of classification (none for a valid detector).
    fn scan(&mut self) -> Result<()> {
        self.candidates.clear();
        self.windows = (0, 0);
        self.evaluations = 0;
        let levels = self.pyramid.levels().len().min(self.hists.len());
        let stride = self.options.stride_px;
        // Room for every window as a candidate, so that a frame of a seen size never allocates.
        let windows: usize = self.pyramid.levels()[..levels]
            .iter()
            .map(|l| ((l.width() - WINDOW_WIDTH_PX) / stride + 1) * ((l.height() - WINDOW_HEIGHT_PX) / stride + 1))
            .sum();
        self.candidates.reserve(windows);
        // With a verifier the score is sqrt(saliency · p), p ≤ 1: a window below min_score² can
        // never reach min_score.
        let gate =
            if self.model.verifier().is_some() { self.options.min_score.powi(2) } else { self.options.min_score };
        self.clear_saliency_map();
        for level in 0..levels {
            let (w, h) = (self.hists[level].width(), self.hists[level].height());
            for y in (0..=h - WINDOW_HEIGHT_PX).step_by(stride) {
                for x in (0..=w - WINDOW_WIDTH_PX).step_by(stride) {
                    let score = self.saliency(level, x, y)?;
                    self.windows.0 += 1;
                    if score > 0.0 {
                        self.windows.1 += 1;
                        self.mark_saliency(level, x, y, score);
                    }
                    if score >= gate {
                        self.candidates.push(Candidate { score, level, x, y });
                    }
                }
            }
        }
        Ok(())
    }

    /// Stage 4: each candidate refined by a local search, overlaps suppressed, and the poses of
    /// the people kept, written to `out` (cleared first).
    ///
    /// # Errors
    /// The errors of classification (none for a valid detector).
    fn peaks(&mut self, out: &mut Vec<Detection>) -> Result<()> {
        out.clear();
        self.detection_votes.clear();
        let stride = self.options.stride_px;
        // Verification first (crate::verify): each candidate's score becomes sqrt(saliency · p),
        // and those under half of min_score go before the refinement, which is what costs. The
        // template is sharp in position: a half-stride move can raise a score by more than a
        // third (the golden frame's left walker goes from under 0.15 to 0.21), so the margin is
        // wide.
        if let Some(v) = self.model.verifier() {
            for c in &mut self.candidates {
                let m = v.margin(&self.hists[c.level], (c.x, c.y), &mut self.verify_buf)?;
                c.score = (c.score * v.probability(m)).sqrt();
            }
            let min = REFINE_FROM * self.options.min_score;
            self.candidates.retain(|c| c.score >= min);
        }
        // Local refinement: each candidate moves to the best of its half-stride neighbours, on the
        // model's histogram grid.
        let g = self.model.hist_grid_px();
        let half = (stride / 2 / g * g).max(g);
        for i in 0..self.candidates.len() {
            let mut best = self.candidates[i];
            let (w, h) = (self.hists[best.level].width(), self.hists[best.level].height());
            let c = self.candidates[i];
            for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let x = c.x as i64 + dx * half as i64;
                let y = c.y as i64 + dy * half as i64;
                if x < 0 || y < 0 || x as usize + WINDOW_WIDTH_PX > w || y as usize + WINDOW_HEIGHT_PX > h {
                    continue;
                }
                let (x, y) = (x as usize, y as usize);
                let mut s = self.saliency(c.level, x, y)?;
                if let Some(v) = self.model.verifier() {
                    // p ≤ 1: a neighbour whose sqrt(saliency) is no better cannot win.
                    if s.sqrt() <= best.score {
                        continue;
                    }
                    let m = v.margin(&self.hists[c.level], (x, y), &mut self.verify_buf)?;
                    s = (s * v.probability(m)).sqrt();
                }
                if s > best.score {
                    best = Candidate { score: s, level: c.level, x, y };
                }
            }
            self.candidates[i] = best;
        }
        if self.model.verifier().is_some() {
            let min = self.options.min_score;
            self.candidates.retain(|c| c.score >= min);
        }
        self.candidates.sort_by(|a, b| {
            b.score.total_cmp(&a.score).then(a.level.cmp(&b.level)).then(a.y.cmp(&b.y)).then(a.x.cmp(&b.x))
        });
        self.kept.clear();
        self.kept.reserve(self.options.max_people);
        for i in 0..self.candidates.len() {
            if self.kept.len() >= self.options.max_people {
                break;
            }
            let c = self.candidates[i];
            let b = self.body_box(&c);
            if self.kept.iter().all(|k| iou(&self.body_box(k), &b) <= self.options.max_overlap) {
                self.kept.push(c);
            }
        }
        for i in 0..self.kept.len() {
            let c = self.kept[i];
            // Classified again: `self.votes` holds the last window's.
            self.saliency(c.level, c.x, c.y)?;
            let votes = &self.votes;
            let Some(class) = best_class(votes) else { continue };
            let info = &self.model.classes()[class];
            let (sx, sy) = self.level_scale(c.level);
            let border = self.options.border_px as f32;
            let mut joints = self.model.mean_pose_2d(votes).unwrap_or([[0.0; 2]; JOINT_COUNT]);
            // About the body box's centre, by the verifier's box scale.
            let (cx, cy, k) = (BODY_CENTRE_X, (BODY_TOP_Y + BODY_BOTTOM_Y) / 2.0, self.box_scale());
            for j in &mut joints {
                if k != 1.0 {
                    *j = [cx + (j[0] - cx) * k, cy + (j[1] - cy) * k];
                }
                j[0] = (c.x as f32 + j[0]) * sx - border;
                j[1] = (c.y as f32 + j[1]) * sy - border;
            }
            let spread = joint_spread(self.model.classes(), votes).unwrap_or([f32::INFINITY; JOINT_COUNT]);
            let joint_confidence = spread.map(|s| c.score * (-(s / 8.0).powi(2)).exp());
            let joints_3d = self.model.mean_pose_3d(votes).unwrap_or([[0.0; 3]; JOINT_COUNT]);
            self.detection_votes.extend_from_slice(votes);
            out.push(Detection {
                joints_3d,
                joint_confidence,
                bbox: self.body_box(&c),
                score: c.score,
                class,
                theta_rad: info.theta_rad,
                mu: info.mu,
                joints,
                window: (c.level, c.x, c.y),
            });
        }
        Ok(())
    }

    /// Frame pixels per pixel of pyramid level `level`.
    fn level_scale(&self, level: usize) -> (f32, f32) {
        self.pyramid.scale(level, self.base.0, self.base.1).unwrap_or((1.0, 1.0))
    }

    /// Copies the 96x160 window at (x, y) of pyramid level `level` of the last frame into `out`
    /// (row-major gray): what hard-negative mining keeps of a false detection.
    ///
    /// # Errors
    /// [`Error::BlockOutside`] for a window outside the level (or a level that was not built),
    /// [`Error::OutputLength`] for a wrong `out`.
    pub fn window_pixels(&self, (level, x, y): (usize, usize, usize), out: &mut [u8]) -> Result<()> {
        const CROP: usize = WINDOW_WIDTH_PX * WINDOW_HEIGHT_PX;
        if out.len() != CROP {
            return Err(Error::OutputLength { what: "window pixels", expected: CROP, actual: out.len() });
        }
        let img = self.pyramid.levels().get(level);
        let (w, h) = img.map_or((0, 0), |i| (i.width(), i.height()));
        let Some(img) = img.filter(|_| x + WINDOW_WIDTH_PX <= w && y + WINDOW_HEIGHT_PX <= h) else {
            return Err(Error::BlockOutside {
                x,
                y,
                width: WINDOW_WIDTH_PX,
                height: WINDOW_HEIGHT_PX,
                image_width: w,
                image_height: h,
            });
        };
        for (row, o) in out.chunks_exact_mut(WINDOW_WIDTH_PX).enumerate() {
            o.copy_from_slice(&img.row(y + row)[x..x + WINDOW_WIDTH_PX]);
        }
        Ok(())
    }

    /// Person height over body box height: the verifier's box scale, 1 without one.
    fn box_scale(&self) -> f32 {
        self.model.verifier().map_or(1.0, Verifier::box_scale)
    }

    /// The body box of a window in frame pixels.
    fn body_box(&self, c: &Candidate) -> [f32; 4] {
        let (sx, sy) = self.level_scale(c.level);
        let k = self.box_scale();
        let (half_width, half_height) = (BODY_HEIGHT_PX / 4.0 * k, BODY_HEIGHT_PX / 2.0 * k);
        let cy = (BODY_TOP_Y + BODY_BOTTOM_Y) / 2.0;
        let b = self.options.border_px as f32;
        [
            (c.x as f32 + BODY_CENTRE_X - half_width) * sx - b,
            (c.y as f32 + cy - half_height) * sy - b,
            (c.x as f32 + BODY_CENTRE_X + half_width) * sx - b,
            (c.y as f32 + cy + half_height) * sy - b,
        ]
    }

    /// The votes over the model's classes of detection `i` of the last frame (in the order
    /// [`Detector::detect`] wrote them), `classes().len()` counts; `None` past the last detection.
    pub fn detection_votes(&self, i: usize) -> Option<&[u32]> {
        let n = self.model.classes().len();
        self.detection_votes.get(i * n..(i + 1) * n)
    }

    /// The last frame's saliency map: for each `cell_px` x `cell_px` square of the frame (cell
    /// `(cx, cy)` covers frame pixels `[cx * cell_px, (cx + 1) * cell_px)` and likewise in y), the
    /// highest saliency of any window, at any level, whose body centre lies in it, a window of a
    /// coarser level covering the cells of its stride at that level's scale; 0 where there was none
    /// or the filter dropped it. It is the scan's saliency (eq. 7.1), before refinement and any
    /// verifier. `cell_px` is the window stride; the grid covers the frame (rounded up), not its
    /// border.
    pub fn saliency_map(&self) -> SaliencyMap<'_> {
        let (width, height) = self.saliency_size;
        SaliencyMap { values: &self.saliency_cells, width, height, cell_px: self.options.stride_px }
    }

    /// Sizes the saliency map for the frame of the pyramid and zeroes it (allocating only for a frame
    /// larger than any before).
    fn clear_saliency_map(&mut self) {
        let b = 2 * self.options.border_px;
        let cell = self.options.stride_px;
        let size = (self.base.0.saturating_sub(b).div_ceil(cell), self.base.1.saturating_sub(b).div_ceil(cell));
        self.saliency_size = size;
        self.saliency_cells.clear();
        self.saliency_cells.resize(size.0 * size.1, 0.0);
    }

    /// Raises to `score` the saliency map's cells under the stride-sized square, at `level`'s scale,
    /// centred on the body centre of window (x, y) of `level`.
    fn mark_saliency(&mut self, level: usize, x: usize, y: usize, score: f32) {
        let (sx, sy) = self.level_scale(level);
        let b = self.options.border_px as f32;
        let stride = self.options.stride_px as f32;
        // The square in cells (a cell is a stride of the frame): one cell at scale 1, more above.
        let (cx, cy) = (((x as f32 + BODY_CENTRE_X) * sx - b) / stride, ((y as f32 + BODY_MID_Y) * sy - b) / stride);
        let (hx, hy) = ((sx - 1.0).max(0.0) / 2.0, (sy - 1.0).max(0.0) / 2.0);
        let (w, h) = self.saliency_size;
        let span = |c: f32, half: f32, n: usize| {
            let (lo, hi) = ((c - half).floor().max(0.0), (c + half).floor().min(n as f32 - 1.0));
            (lo as usize, hi as usize, lo <= hi)
        };
        let ((x0, x1, in_x), (y0, y1, in_y)) = (span(cx, hx, w), span(cy, hy, h));
        if !(in_x && in_y) {
            return;
        }
        for row in self.saliency_cells[y0 * w..(y1 + 1) * w].chunks_exact_mut(w) {
            row[x0..=x1].iter_mut().for_each(|v| *v = v.max(score));
        }
    }
}

/// The height of the window's body centre, window pixels.
const BODY_MID_Y: f32 = (BODY_TOP_Y + BODY_BOTTOM_Y) / 2.0;

/// A saliency map ([`Detector::saliency_map`]): `width` x `height` cells, row-major, each the peak
/// saliency in [0, 1] of the windows centred in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaliencyMap<'a> {
    /// The cells, row-major.
    pub values: &'a [f32],
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Frame pixels per cell side.
    pub cell_px: usize,
}

/// With a verifier, candidates scoring at least this fraction of `min_score` are refined (at 0.75
/// the golden frame loses a walker; refining all of them costs 8 ms more a 640x480 frame).
const REFINE_FROM: f32 = 0.5;

/// Intersection over union of two boxes `[x1, y1, x2, y2]`.
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cascade::{ClassInfo, Ensemble, Rejector, Tree};
    use crate::gradient::{Binning, BinningOptions};
    use crate::hog::{BlockAspect, BlockShape, BlockShapeOptions};
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    /// A rejector accepting a 16x16 block at window (40, 72) whose gradients are in `bins`.
    fn oriented(bins: &[usize]) -> Rejector {
        let shape =
            BlockShape::from_options(&BlockShapeOptions { width_px: 16, cells: 2, aspect: BlockAspect::Square })
                .unwrap();
        let mut weights = vec![0.0; 36];
        for cell in 0..4 {
            for &b in bins {
                weights[cell * 9 + b] = 1.0;
            }
        }
        Rejector { x: 40, y: 72, shape, weights, cut: 1.7 }
    }

    /// Two classes: vertical stripes (class 0) or horizontal ones (class 1) at the window's
    /// (40, 72); 20 stored cascades, all alike.
    fn model() -> Cascades {
        let info = |k: usize| ClassInfo {
            mu: 0.5 * k as f32,
            theta_rad: 0.0,
            pose_2d: [[48.0, 32.0 + 8.0 * k as f32]; JOINT_COUNT],
            pose_3d: [[0.0; 3]; JOINT_COUNT],
        };
        let tree = Tree { children: vec![vec![], vec![], vec![0, 1]] };
        let pools = vec![vec![oriented(&[0, 8])], vec![oriented(&[4])], vec![]];
        let ensemble = Ensemble::from_phi(3, vec![0; 3 * 20]).unwrap();
        let binning = Binning::from_options(&BinningOptions::default()).unwrap();
        Cascades::new(binning, (0, 0), vec![info(0), info(1)], tree, pools, ensemble).unwrap()
    }

    /// A flat frame with vertical stripes in the 16x16 square at (144, 104), where the window at
    /// (104, 32) of level 0 has its block.
    fn frame(stripes: bool) -> GrayImage {
        let (w, h) = (300, 260);
        let mut px = vec![128u8; w * h];
        if stripes {
            for y in 104..120 {
                for x in 144..160 {
                    px[y * w + x] = if (x / 2) % 2 == 0 { 30 } else { 220 };
                }
            }
        }
        GrayImage::from_vec(w, h, px).unwrap()
    }

    fn options() -> DetectOptions {
        DetectOptions { cascades: 20, filter_cascades: 2, ..DetectOptions::default() }
    }

    #[test]
    fn a_pattern_is_found_once_where_it_is_and_a_blank_frame_gives_nothing() {
        let mut d = Detector::new(model(), &options()).unwrap();
        let mut out = Vec::new();
        d.detect(&frame(true), &mut out).unwrap();
        assert_eq!(out.len(), 1, "{out:?}");
        let p = &out[0];
        assert_eq!((p.class, p.score, p.window.0), (0, 1.0, 0));
        let expected = [128.0, 64.0, 176.0, 160.0];
        for (a, b) in p.bbox.iter().zip(expected) {
            assert!((a - b).abs() <= 8.0, "{:?} vs {expected:?}", p.bbox);
        }
        // Only class 0 voted: every joint is as sure as the detection.
        assert_eq!(p.joint_confidence, [1.0; JOINT_COUNT]);
        // The joints are the class's mean pose, moved to the window.
        assert_eq!(p.joints[0], [p.window.1 as f32 + 48.0, p.window.2 as f32 + 32.0]);
        assert!(d.windows.0 > 100 && d.windows.1 < d.windows.0 / 4, "{:?}", d.windows);
        d.detect(&frame(false), &mut out).unwrap();
        assert!(out.is_empty());
        assert_eq!(d.windows.1, 0);
        // The window of the detection holds the stripes.
        let mut px = vec![0u8; 96 * 160];
        d.detect(&frame(true), &mut out).unwrap();
        d.window_pixels(out[0].window, &mut px).unwrap();
        let (wx, wy) = (out[0].window.1, out[0].window.2);
        assert_eq!((px[(108 - wy) * 96 + (144 - wx)], px[(108 - wy) * 96 + (146 - wx)]), (30, 220));
        assert!(d.window_pixels((0, 250, 0), &mut px).is_err());
        assert!(d.window_pixels((9, 0, 0), &mut px).is_err());
        // A frame shorter than the smallest person sought is an error that changes nothing; one
        // that holds such a person but not the window has no level and no detection.
        let before = out.clone();
        let err = d.detect(&GrayImage::from_vec(50, 50, vec![0; 2500]).unwrap(), &mut out).unwrap_err();
        assert!(err.to_string().contains("min_height_px"), "{err}");
        assert_eq!(out, before);
        d.detect(&GrayImage::from_vec(60, 100, vec![0; 6000]).unwrap(), &mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn a_verifier_rescores_the_proposals_and_its_box_scale_grows_box_and_pose() {
        let bins = model().binning().bins();
        let verifier = |bias: f32| {
            let v = Verifier::new(bins, vec![0.0; Verifier::dims(bins)], bias, (1.0, 0.0), 1.25).unwrap();
            model().with_verifier(v).unwrap()
        };
        let mut out = Vec::new();
        // A flat template: p = sigmoid(0) = 1/2 everywhere, so the score is sqrt(1 · 1/2).
        let mut d = Detector::new(verifier(0.0), &options()).unwrap();
        d.detect(&frame(true), &mut out).unwrap();
        assert_eq!(out.len(), 1, "{out:?}");
        let p = &out[0];
        assert!((p.score - 0.5f32.sqrt()).abs() < 1e-6, "{}", p.score);
        let (wx, wy) = (p.window.1 as f32, p.window.2 as f32);
        // The body box (48 x 96 about the window's (48, 80)) and the pose, 1.25 times larger.
        assert_eq!(p.bbox, [wx + 18.0, wy + 20.0, wx + 78.0, wy + 140.0]);
        assert_eq!(p.joints[0], [wx + 48.0, wy + 20.0]);
        // A template that says no to everything leaves nobody, and blank frames still give nobody.
        let mut d = Detector::new(verifier(-20.0), &options()).unwrap();
        d.detect(&frame(true), &mut out).unwrap();
        assert!(out.is_empty(), "{out:?}");
        d.detect(&frame(false), &mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn a_border_finds_a_pattern_whose_window_leaves_the_frame() {
        // The stripes at x 20..36: their window would start at x = -20.
        let (w, h) = (200, 260);
        let mut px = vec![128u8; w * h];
        for y in 104..120 {
            for x in 20..36 {
                px[y * w + x] = if (x / 2) % 2 == 0 { 30 } else { 220 };
            }
        }
        let frame = GrayImage::from_vec(w, h, px).unwrap();
        let mut out = Vec::new();
        let mut d = Detector::new(model(), &options()).unwrap();
        d.detect(&frame, &mut out).unwrap();
        assert!(out.is_empty(), "{out:?}");
        let mut d = Detector::new(model(), &DetectOptions { border_px: 20, ..options() }).unwrap();
        d.detect(&frame, &mut out).unwrap();
        assert_eq!(out.len(), 1, "{out:?}");
        // Boxes and joints are in the frame's pixels, not the bordered image's.
        let expected = [4.0, 64.0, 52.0, 160.0];
        for (a, b) in out[0].bbox.iter().zip(expected) {
            assert!((a - b).abs() <= 4.0, "{:?} vs {expected:?}", out[0].bbox);
        }
        assert!((out[0].joints[0][0] - (-20.0 + 48.0)).abs() <= 4.0, "{:?}", out[0].joints[0]);
        assert!(Detector::new(model(), &DetectOptions { border_px: 10_000, ..options() }).is_err());
    }

    #[test]
    fn online_randomization_and_filtering_give_the_same_people_here() {
        let mut out = Vec::new();
        for o in [
            DetectOptions { online_seed: Some(5), ..options() },
            DetectOptions { filter_cascades: 0, ..options() },
            DetectOptions { online_seed: Some(5), filter_cascades: 0, ..options() },
        ] {
            let mut d = Detector::new(model(), &o).unwrap();
            d.detect(&frame(true), &mut out).unwrap();
            assert_eq!(out.len(), 1, "{o:?}");
            assert_eq!(out[0].class, 0);
            let first = out.clone();
            d.detect(&frame(true), &mut out).unwrap();
            assert_eq!(out, first, "not reproducible with {o:?}");
        }
    }

    #[test]
    fn bad_options_are_named() {
        let bad = [
            DetectOptions { stride_px: 0, ..options() },
            DetectOptions { scale_step: 1.0, ..options() },
            DetectOptions { cascades: 0, ..options() },
            DetectOptions { cascades: 21, ..options() },
            DetectOptions { filter_cascades: 30, cascades: 20, ..options() },
            DetectOptions { min_score: f32::NAN, ..options() },
            DetectOptions { min_score: 0.0, ..options() },
            DetectOptions { max_overlap: -0.1, ..options() },
            DetectOptions { max_people: 0, ..options() },
            DetectOptions { min_height_px: f32::NAN, ..options() },
            DetectOptions { min_height_px: 20.0, ..options() },
            DetectOptions { min_height_px: 200.0, ..options() },
        ];
        for o in bad {
            assert!(matches!(Detector::new(model(), &o), Err(Error::InvalidOption { .. })), "{o:?}");
        }
        // More cascades than stored is fine when they are drawn on line.
        assert!(Detector::new(model(), &DetectOptions { cascades: 50, online_seed: Some(1), ..options() }).is_ok());
        assert_eq!(iou(&[0.0, 0.0, 2.0, 2.0], &[1.0, 1.0, 3.0, 3.0]), 1.0 / 7.0);
        assert_eq!(iou(&[0.0, 0.0, 1.0, 1.0], &[2.0, 2.0, 3.0, 3.0]), 0.0);
    }

    #[test]
    fn each_detection_keeps_its_votes_and_the_saliency_map_peaks_under_it() {
        let mut d = Detector::new(model(), &options()).unwrap();
        let mut out = Vec::new();
        d.detect(&frame(true), &mut out).unwrap();
        assert_eq!(out.len(), 1);
        // Every cascade voted for class 0 only.
        assert_eq!(d.detection_votes(0), Some(&[20, 0][..]));
        assert_eq!(d.detection_votes(1), None);
        let map = d.saliency_map();
        assert_eq!((map.width, map.height, map.cell_px), (300usize.div_ceil(8), 260usize.div_ceil(8), 8));
        assert_eq!(map.values.len(), map.width * map.height);
        let peak = map.values.iter().copied().fold(0.0, f32::max);
        assert_eq!(peak, 1.0);
        // The detection's body centre is in a cell at the peak.
        let b = out[0].bbox;
        let (cx, cy) = (((b[0] + b[2]) / 2.0) as usize / 8, ((b[1] + b[3]) / 2.0) as usize / 8);
        let near = (cy.saturating_sub(1)..=cy + 1)
            .flat_map(|y| (cx.saturating_sub(1)..=cx + 1).map(move |x| (x, y)))
            .any(|(x, y)| map.values[y * map.width + x] == 1.0);
        assert!(near, "no peak near ({cx}, {cy})");
        // A blank frame: no votes kept, an empty map of the same size.
        d.detect(&frame(false), &mut out).unwrap();
        assert_eq!(d.detection_votes(0), None);
        assert!(d.saliency_map().values.iter().all(|&v| v == 0.0));
    }
}
