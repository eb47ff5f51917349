//! Tracking by detection (thesis ch. 3 and 7, the webcam mode of the tracker issue): each person is
//! a track with a constant-velocity Kalman filter on their box centre and height, detections are
//! matched to the tracks' predicted boxes by overlap, and the joints are smoothed in the box's own
//! frame, so that a moving person's skeleton follows the filtered box without lag and jitters less.
//!
//! - **State**, per axis (centre x, centre y, height): value and rate per millisecond, with the
//!   discrete white-noise-acceleration model; time steps come from the caller's timestamps.
//! - **Matching**: greedy on intersection over union of the predicted box and the detection,
//!   highest first, at least `min_iou`; a detection left over starts a track, a track left over
//!   coasts on its prediction and is dropped after `max_missed` frames without a match.
//! - **Pose**: joints as offsets from the box centre in box heights, averaged exponentially
//!   (`joint_smoothing` of the old estimate kept each frame); the body-centred 3D joints averaged
//!   the same way, the viewpoint θ on the circle the same way, the phase µ taken from the latest
//!   detection.
//!
//! Ids are 1, 2, 3, ... in order of birth, so a seeded detector gives the same tracks every run.

use crate::cascade::Pose3d;
use crate::detect::{iou, Detection};
use crate::error::{Error, Result};
use crate::skeleton::{Pose2d, JOINT_COUNT};

/// Options of [`Tracker::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerOptions {
    /// The least overlap (IoU) of a detection with a track's predicted box for them to match.
    pub min_iou: f32,
    /// Frames a track may go unmatched (coasting on its prediction) before it is dropped.
    pub max_missed: usize,
    /// Standard deviation of the acceleration the filter allows, in box heights per second².
    pub acceleration: f32,
    /// Standard deviation of a detection's centre and height, in box heights.
    pub measurement: f32,
    /// How much of the old joint estimate is kept each frame, in [0, 1) (0: the latest detection's).
    pub joint_smoothing: f32,
    /// The most tracks kept at once (the oldest coasting ones go first).
    pub max_tracks: usize,
}

impl Default for TrackerOptions {
    /// IoU 0.3, 5 missed frames, 2 heights/s² of acceleration, 5 % of a height of measurement
    /// noise, half the old joints kept, 32 tracks.
    fn default() -> Self {
        Self { min_iou: 0.3, max_missed: 5, acceleration: 2.0, measurement: 0.05, joint_smoothing: 0.5, max_tracks: 32 }
    }
}

/// One tracked person, as [`Tracker::update`] reports them.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Stable over the track's life; 1 for the first track ever started.
    pub id: u64,
    /// The filtered body box `[x1, y1, x2, y2]`, frame pixels.
    pub bbox: [f32; 4],
    /// The smoothed joints, frame pixels.
    pub joints: Pose2d,
    /// The smoothed 3D joints, body-centred metres as the detections' (Z up, facing +Y at θ = 0).
    pub joints_3d: Pose3d,
    /// The latest matched detection's score.
    pub score: f32,
    /// The smoothed viewpoint θ, radians in (-π, π].
    pub theta_rad: f32,
    /// The latest matched detection's gait phase µ.
    pub mu: f32,
    /// Velocity of the box centre, pixels per second.
    pub velocity_px_s: [f32; 2],
    /// Frames since the track started.
    pub age: usize,
}

/// One axis of the constant-velocity filter: value, rate per ms and their covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    x: f64,
    v: f64,
    /// Covariance [[pxx, pxv], [pxv, pvv]].
    p: [f64; 3],
}

impl Axis {
    fn new(x: f64, sd: f64, rate_sd: f64) -> Self {
        Self { x, v: 0.0, p: [sd * sd, 0.0, rate_sd * rate_sd] }
    }

    /// Predicts `dt` ms ahead with white-noise acceleration of spectral density `q`.
    fn predict(&mut self, dt: f64, q: f64) {
        let [pxx, pxv, pvv] = self.p;
        self.x += self.v * dt;
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt, dt * dt * dt * dt);
        self.p = [pxx + 2.0 * dt * pxv + dt2 * pvv + q * dt4 / 4.0, pxv + dt * pvv + q * dt3 / 2.0, pvv + q * dt2];
    }

    /// Updates with a measurement `z` of variance `r`.
    fn update(&mut self, z: f64, r: f64) {
        let [pxx, pxv, pvv] = self.p;
        let s = pxx + r;
        let (kx, kv) = (pxx / s, pxv / s);
        let innovation = z - self.x;
        self.x += kx * innovation;
        self.v += kv * innovation;
        self.p = [(1.0 - kx) * pxx, (1.0 - kx) * pxv, pvv - kv * pxv];
    }
}

/// A track's filter and pose.
#[derive(Debug, Clone, PartialEq)]
struct State {
    id: u64,
    axes: [Axis; 3],
    /// Box width over height, of the latest detection.
    aspect: f32,
    /// Joints as offsets from the box centre, in box heights.
    relative: Pose2d,
    pose_3d: Pose3d,
    theta: (f32, f32),
    score: f32,
    mu: f32,
    age: usize,
    missed: usize,
}

impl State {
    fn predicted_box(&self) -> [f32; 4] {
        let [cx, cy, h] = self.axes.map(|a| a.x as f32);
        let w = h * self.aspect;
        [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]
    }
}

/// The centre, height, aspect and box-relative joints of a detection.
fn measure(d: &Detection) -> ([f64; 3], f32, Pose2d) {
    let b = d.bbox;
    let (cx, cy, h) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0, (b[3] - b[1]).max(1.0));
    let relative = d.joints.map(|j| [(j[0] - cx) / h, (j[1] - cy) / h]);
    ([f64::from(cx), f64::from(cy), f64::from(h)], (b[2] - b[0]) / h, relative)
}

/// Tracks people over frames from their detections.
#[derive(Debug, Clone)]
pub struct Tracker {
    options: TrackerOptions,
    tracks: Vec<State>,
    next_id: u64,
    last_ms: Option<f64>,
    /// (IoU, track, detection) candidates of one frame, and which are taken.
    pairs: Vec<(f32, usize, usize)>,
    track_taken: Vec<bool>,
    detection_taken: Vec<bool>,
}

impl Tracker {
    /// A tracker with no tracks.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] naming the first bad option: an IoU outside (0, 1], noise that is
    /// not positive and finite, smoothing outside [0, 1), or room for no track.
    pub fn new(options: &TrackerOptions) -> Result<Self> {
        let o = *options;
        let bad = |name: &'static str, value: f32, expected: &'static str| {
            Err(Error::InvalidOption { name, value: value.to_string(), expected })
        };
        if !(o.min_iou > 0.0 && o.min_iou <= 1.0) {
            return bad("min_iou", o.min_iou, "an intersection over union in (0, 1]");
        }
        if !(o.acceleration.is_finite() && o.acceleration > 0.0) {
            return bad("acceleration", o.acceleration, "a positive, finite deviation in box heights per second²");
        }
        if !(o.measurement.is_finite() && o.measurement > 0.0) {
            return bad("measurement", o.measurement, "a positive, finite deviation in box heights");
        }
        if !(0.0..1.0).contains(&o.joint_smoothing) {
            return bad("joint_smoothing", o.joint_smoothing, "a fraction in [0, 1)");
        }
        if o.max_tracks == 0 {
            return bad("max_tracks", 0.0, "at least 1");
        }
        Ok(Self {
            options: o,
            tracks: Vec::with_capacity(o.max_tracks),
            next_id: 1,
            last_ms: None,
            pairs: Vec::new(),
            track_taken: Vec::with_capacity(o.max_tracks),
            detection_taken: Vec::new(),
        })
    }

    /// Forgets every track (ids keep counting up).
    pub fn reset(&mut self) {
        self.tracks.clear();
        self.last_ms = None;
    }

    /// Advances the tracks to the frame at `timestamp_ms` (any monotonic clock in milliseconds)
    /// with its `detections`, and writes the tracks matched in this frame to `out` (cleared first),
    /// oldest first. Tracks coasting on their prediction are kept, not reported.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a timestamp that is not finite or earlier than the last one,
    /// and for a detection whose box is not finite; the tracker and `out` are then unchanged.
    ///
    /// # Allocations
    /// None once it has seen as many detections in a frame (and tracks) as now.
    pub fn update(&mut self, detections: &[Detection], timestamp_ms: f64, out: &mut Vec<Track>) -> Result<()> {
        self.check_timestamp(timestamp_ms)?;
        if let Some(d) = detections.iter().find(|d| !d.bbox.iter().all(|v| v.is_finite()) || d.bbox[3] <= d.bbox[1]) {
            return Err(Error::InvalidOption {
                name: "detection box",
                value: format!("{:?}", d.bbox),
                expected: "finite [x1, y1, x2, y2] with y2 > y1",
            });
        }
        let o = self.options;
        let dt = self.last_ms.map_or(0.0, |t| timestamp_ms - t);
        self.last_ms = Some(timestamp_ms);
        // Predict every track; the noise scales with the track's height.
        for t in &mut self.tracks {
            let h = t.axes[2].x.max(1.0);
            let q = (f64::from(o.acceleration) * h / 1e6).powi(2);
            for a in &mut t.axes {
                a.predict(dt, q);
            }
        }
        // Candidate pairs, best overlap first; greedy assignment.
        self.pairs.clear();
        for (ti, t) in self.tracks.iter().enumerate() {
            let b = t.predicted_box();
            for (di, d) in detections.iter().enumerate() {
                let overlap = iou(&b, &d.bbox);
                if overlap >= o.min_iou {
                    self.pairs.push((overlap, ti, di));
                }
            }
        }
        self.pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.track_taken.clear();
        self.track_taken.resize(self.tracks.len(), false);
        self.detection_taken.clear();
        self.detection_taken.resize(detections.len(), false);
        let keep = o.joint_smoothing;
        for &(_, ti, di) in &self.pairs {
            if self.track_taken[ti] || self.detection_taken[di] {
                continue;
            }
            self.track_taken[ti] = true;
            self.detection_taken[di] = true;
            let d = &detections[di];
            let (z, aspect, relative) = measure(d);
            let t = &mut self.tracks[ti];
            let r = (f64::from(o.measurement) * z[2]).powi(2);
            for (a, &z) in t.axes.iter_mut().zip(&z) {
                a.update(z, r);
            }
            t.aspect = aspect;
            for (old, new) in t.relative.iter_mut().zip(&relative) {
                *old = [keep * old[0] + (1.0 - keep) * new[0], keep * old[1] + (1.0 - keep) * new[1]];
            }
            for (old, new) in t.pose_3d.iter_mut().zip(&d.joints_3d) {
                *old = std::array::from_fn(|i| keep * old[i] + (1.0 - keep) * new[i]);
            }
            let (s, c) = d.theta_rad.sin_cos();
            t.theta = (keep * t.theta.0 + (1.0 - keep) * s, keep * t.theta.1 + (1.0 - keep) * c);
            (t.score, t.mu, t.missed) = (d.score, d.mu, 0);
        }
        for (t, &taken) in self.tracks.iter_mut().zip(&self.track_taken) {
            t.age += 1;
            if !taken {
                t.missed += 1;
            }
        }
        self.tracks.retain(|t| t.missed <= o.max_missed);
        // New tracks from the detections left over, strongest first while there is room (the
        // coasting track missed longest makes way).
        for (di, d) in detections.iter().enumerate() {
            if self.detection_taken[di] {
                continue;
            }
            if self.tracks.len() >= o.max_tracks {
                let Some(worst) = (0..self.tracks.len())
                    .filter(|&i| self.tracks[i].missed > 0)
                    .max_by_key(|&i| self.tracks[i].missed)
                else {
                    break;
                };
                self.tracks.remove(worst);
            }
            let (z, aspect, relative) = measure(d);
            let sd = f64::from(o.measurement) * z[2];
            // An unknown rate: up to about a height a second.
            let rate_sd = z[2] / 1000.0;
            let (s, c) = d.theta_rad.sin_cos();
            self.tracks.push(State {
                id: self.next_id,
                axes: [Axis::new(z[0], sd, rate_sd), Axis::new(z[1], sd, rate_sd), Axis::new(z[2], sd, rate_sd)],
                aspect,
                relative,
                pose_3d: d.joints_3d,
                theta: (s, c),
                score: d.score,
                mu: d.mu,
                age: 1,
                missed: 0,
            });
            self.next_id += 1;
        }
        out.clear();
        for t in self.tracks.iter().filter(|t| t.missed == 0) {
            let b = t.predicted_box();
            let (cx, cy, h) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0, b[3] - b[1]);
            let mut joints = [[0.0f32; 2]; JOINT_COUNT];
            for (j, r) in joints.iter_mut().zip(&t.relative) {
                *j = [cx + r[0] * h, cy + r[1] * h];
            }
            out.push(Track {
                id: t.id,
                bbox: b,
                joints,
                joints_3d: t.pose_3d,
                score: t.score,
                theta_rad: t.theta.0.atan2(t.theta.1),
                mu: t.mu,
                velocity_px_s: [(t.axes[0].v * 1000.0) as f32, (t.axes[1].v * 1000.0) as f32],
                age: t.age,
            });
        }
        Ok(())
    }

    /// Whether `update` would take a frame at `timestamp_ms` (finite, not earlier than the last
    /// frame's), so that a caller can check before doing the frame's work.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a timestamp `update` rejects.
    pub fn check_timestamp(&self, timestamp_ms: f64) -> Result<()> {
        if !timestamp_ms.is_finite() || self.last_ms.is_some_and(|t| timestamp_ms < t) {
            return Err(Error::InvalidOption {
                name: "timestamp_ms",
                value: timestamp_ms.to_string(),
                expected: "finite milliseconds, not earlier than the last frame's",
            });
        }
        Ok(())
    }

    /// Tracks alive (matched or coasting).
    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    /// Whether no track is alive.
    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    /// A detection of a person of height `h` centred at (cx, cy), its joints on a vertical line.
    fn det(cx: f32, cy: f32, h: f32, theta: f32) -> Detection {
        let joints = std::array::from_fn(|j| [cx, cy - h / 2.0 + h * j as f32 / 12.0]);
        Detection {
            bbox: [cx - h / 4.0, cy - h / 2.0, cx + h / 4.0, cy + h / 2.0],
            score: 0.6,
            class: 0,
            theta_rad: theta,
            mu: 0.25,
            joints,
            joint_confidence: [0.5; JOINT_COUNT],
            joints_3d: [[0.0; 3]; JOINT_COUNT],
            window: (0, 0, 0),
        }
    }

    /// Two walkers crossing the frame in opposite directions at 30 fps, detected with 3 px of
    /// noise on the centre and 2 % on the height.
    fn walk(frames: usize, seed: u64) -> Vec<Vec<Detection>> {
        let mut rng = Rng::new(seed);
        (0..frames)
            .map(|k| {
                let t = k as f32 / 30.0;
                [(100.0 + 60.0 * t, 240.0, 160.0, 1.5), (540.0 - 45.0 * t, 260.0, 140.0, -1.5)]
                    .iter()
                    .map(|&(x, y, h, th)| {
                        det(x + 3.0 * rng.normal(), y + 3.0 * rng.normal(), h * (1.0 + 0.02 * rng.normal()), th)
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn two_walkers_keep_their_ids_and_their_boxes_are_steadier_than_the_detections() {
        let frames = walk(90, 3);
        let mut tracker = Tracker::new(&TrackerOptions::default()).unwrap();
        let mut out = Vec::new();
        let (mut raw_err, mut filtered_err) = (0.0f32, 0.0f32);
        for (k, dets) in frames.iter().enumerate() {
            tracker.update(dets, k as f64 * 1000.0 / 30.0, &mut out).unwrap();
            assert_eq!(out.len(), 2, "frame {k}");
            let t = k as f32 / 30.0;
            let truth = [100.0 + 60.0 * t, 540.0 - 45.0 * t];
            for tr in &out {
                // Track 1 is the left walker, born first, and stays so.
                let i = (tr.id - 1) as usize;
                assert!(i < 2, "frame {k}: id {}", tr.id);
                if k >= 15 {
                    filtered_err += ((tr.bbox[0] + tr.bbox[2]) / 2.0 - truth[i]).abs();
                    let d = &dets[i];
                    raw_err += ((d.bbox[0] + d.bbox[2]) / 2.0 - truth[i]).abs();
                }
            }
        }
        assert!(filtered_err < 0.8 * raw_err, "filtered {filtered_err} vs raw {raw_err}");
        // The velocity is learnt: 60 px/s to the right for the first walker.
        let first = out.iter().find(|t| t.id == 1).unwrap();
        assert!((first.velocity_px_s[0] - 60.0).abs() < 20.0, "{:?}", first.velocity_px_s);
        assert!((first.theta_rad - 1.5).abs() < 1e-3);
        assert_eq!(first.age, 90);
    }

    #[test]
    fn a_missed_frame_keeps_the_id_and_a_long_absence_ends_the_track() {
        let frames = walk(40, 4);
        let options = TrackerOptions { max_missed: 3, ..TrackerOptions::default() };
        let mut tracker = Tracker::new(&options).unwrap();
        let mut out = Vec::new();
        for (k, dets) in frames.iter().enumerate() {
            // The second walker is not detected in frames 10-11 (short) and 20-29 (long).
            let shown: Vec<Detection> =
                if (10..12).contains(&k) || (20..30).contains(&k) { dets[..1].to_vec() } else { dets.clone() };
            tracker.update(&shown, k as f64 * 33.3, &mut out).unwrap();
            let ids: Vec<u64> = out.iter().map(|t| t.id).collect();
            match k {
                10 | 11 => assert_eq!(ids, [1]),
                12..=19 => assert_eq!(ids, [1, 2], "frame {k}"),
                20..=29 => assert_eq!(ids, [1]),
                _ if k >= 30 => assert_eq!(ids, [1, 3], "frame {k}: back after the track ended, a new id"),
                _ => {}
            }
        }
        assert_eq!(tracker.len(), 2);
    }

    #[test]
    fn bad_times_boxes_and_options_are_errors_that_change_nothing() {
        let mut tracker = Tracker::new(&TrackerOptions::default()).unwrap();
        let mut out = Vec::new();
        tracker.update(&[det(100.0, 100.0, 80.0, 0.0)], 100.0, &mut out).unwrap();
        let before = (out.clone(), tracker.len());
        assert!(tracker.update(&[], f64::NAN, &mut out).is_err());
        assert!(tracker.update(&[], 50.0, &mut out).is_err());
        let mut nan = det(100.0, 100.0, 80.0, 0.0);
        nan.bbox[0] = f32::NAN;
        assert!(tracker.update(&[nan], 200.0, &mut out).is_err());
        assert_eq!((out, tracker.len()), before);
        for o in [
            TrackerOptions { min_iou: 0.0, ..TrackerOptions::default() },
            TrackerOptions { acceleration: f32::NAN, ..TrackerOptions::default() },
            TrackerOptions { measurement: -1.0, ..TrackerOptions::default() },
            TrackerOptions { joint_smoothing: 1.0, ..TrackerOptions::default() },
            TrackerOptions { max_tracks: 0, ..TrackerOptions::default() },
        ] {
            assert!(matches!(Tracker::new(&o), Err(Error::InvalidOption { .. })), "{o:?}");
        }
    }

    #[test]
    fn the_same_detections_give_the_same_tracks_and_room_is_capped() {
        let run = || {
            let mut tracker = Tracker::new(&TrackerOptions::default()).unwrap();
            let mut out = Vec::new();
            let mut all = Vec::new();
            for (k, dets) in walk(20, 9).iter().enumerate() {
                tracker.update(dets, k as f64 * 33.0, &mut out).unwrap();
                all.extend(out.iter().cloned());
            }
            all
        };
        assert_eq!(run(), run());
        let mut tracker = Tracker::new(&TrackerOptions { max_tracks: 3, ..TrackerOptions::default() }).unwrap();
        let many: Vec<Detection> = (0..6).map(|i| det(60.0 + 100.0 * i as f32, 200.0, 80.0, 0.0)).collect();
        let mut out = Vec::new();
        tracker.update(&many, 0.0, &mut out).unwrap();
        assert_eq!((tracker.len(), out.len()), (3, 3));
    }

    #[test]
    fn the_3d_pose_is_smoothed_like_the_joints() {
        let mut tracker = Tracker::new(&TrackerOptions { joint_smoothing: 0.25, ..TrackerOptions::default() }).unwrap();
        let mut out = Vec::new();
        let mut d = det(100.0, 100.0, 80.0, 0.0);
        d.joints_3d = [[0.0, 0.0, 1.0]; JOINT_COUNT];
        tracker.update(&[d.clone()], 0.0, &mut out).unwrap();
        assert_eq!(out[0].joints_3d, d.joints_3d, "a new track starts from its detection's pose");
        d.joints_3d = [[0.4, -0.8, 2.0]; JOINT_COUNT];
        tracker.update(&[d], 40.0, &mut out).unwrap();
        // A quarter of the old, three quarters of the new.
        for j in out[0].joints_3d {
            assert!(j.iter().zip([0.3, -0.6, 1.75]).all(|(a, b)| (a - b).abs() < 1e-6), "{j:?}");
        }
    }
}
