//! The tracker's generative model (thesis sect. 5.2): from a point (µ, θ) of the pose-viewpoint
//! torus to the oriented 3D pose (eq. 5.2) and, for each of the N_v training views, to the
//! view-based silhouette, N_l contour landmarks augmented with the 13 2D joints (eqs. 5.4-5.5).
//! Each map is an [`RbfRegressor`] on the torus point, learnt by a Relevance Vector Machine
//! (`cascade-pose train torus`); the blob is `models/torus-vN.bin` ([`crate::model::torus`]).
//!
//! # Frames
//!
//! - **Oriented pose**: metres, Z up, in the frame of a camera at azimuth 0 ([`crate::geometry::camera`]):
//!   the canonical pose (facing +Y) turned about Z by -θ, so that the camera on +Y sees it from θ.
//!   Its ground point (under the hips' midpoint) is at the origin.
//! - **Silhouette plane**: the training view v is a level camera at azimuth θ_v. Its landmarks and
//!   joints are stored on the vertical plane Π_v through the body's ground point that faces that
//!   camera: `u` metres along the camera's right vector, `h` metres above the ground. These are the
//!   plane coordinates of [`crate::geometry::homography`], so `H_{I←Π}` of a scene maps them into
//!   any image (the thesis's `H_{Φv←Π}` of the training view is the identity here, since the
//!   training views are rendered orthographically straight onto Π_v).
//! - **Landmarks** run from the top of the head down the image's left side, round the feet and back
//!   up the right side (sect. 2.2.2's fixed points FP1-FP3 split them into three runs). Those above
//!   the line at a third of the height ([`TorusModel::is_upper`]) are the upper body, matched alone
//!   while a person stands still (sect. 5.4.1).

use crate::error::{Error, Result};
use crate::regress::RbfRegressor;
use crate::skeleton::JOINT_COUNT;
use crate::torus::{torus_point, wrap_angle};

/// The most training views.
pub const MAX_VIEWS: usize = 64;

/// The most contour landmarks per silhouette.
pub const MAX_LANDMARKS: usize = 480;

/// One training view's silhouette regressor.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewModel {
    /// The view's azimuth θ_v in radians, in [-π, π).
    pub theta_rad: f32,
    /// From the torus point to 2 x (N_l + 13) plane coordinates: (u, h) of every landmark, then of
    /// every joint.
    pub silhouette: RbfRegressor,
}

/// A validated torus model.
#[derive(Debug, Clone, PartialEq)]
pub struct TorusModel {
    landmarks: usize,
    /// Landmarks [0, upper.0) and [upper.1, landmarks) are above the 1/3-height line.
    upper: (usize, usize),
    pose: RbfRegressor,
    views: Vec<ViewModel>,
}

fn invalid(name: &'static str, value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name, value, expected }
}

impl TorusModel {
    /// A model of `landmarks` contour points, of which `[0, upper.0)` and `[upper.1, landmarks)`
    /// belong to the upper body, the pose regressor (39 outputs: x, y, z per joint) and the views in
    /// increasing θ_v.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for no landmarks or views, an upper-body split outside the
    /// landmarks, a pose regressor without 39 outputs, a view regressor without 2 x (landmarks +
    /// 13) outputs, view angles that are not finite, not in [-π, π) or not increasing;
    /// [`Error::LimitExceeded`] past [`MAX_VIEWS`] or [`MAX_LANDMARKS`].
    pub fn new(landmarks: usize, upper: (usize, usize), pose: RbfRegressor, views: Vec<ViewModel>) -> Result<Self> {
        if landmarks > MAX_LANDMARKS {
            return Err(Error::LimitExceeded {
                what: "landmarks",
                value: landmarks as u64,
                limit: MAX_LANDMARKS as u64,
            });
        }
        if views.len() > MAX_VIEWS {
            return Err(Error::LimitExceeded { what: "views", value: views.len() as u64, limit: MAX_VIEWS as u64 });
        }
        if landmarks < 3 {
            return Err(invalid("landmarks", landmarks.to_string(), "at least 3 contour landmarks"));
        }
        if !(upper.0 <= upper.1 && upper.1 <= landmarks) {
            return Err(invalid("upper landmarks", format!("{upper:?}"), "a split 0 <= a <= b <= landmarks"));
        }
        if pose.outputs() != 3 * JOINT_COUNT {
            return Err(invalid("pose regressor", pose.outputs().to_string(), "39 outputs (13 joints x 3)"));
        }
        if views.is_empty() {
            return Err(invalid("views", "0".into(), "at least one training view"));
        }
        let outputs = 2 * (landmarks + JOINT_COUNT);
        let mut last = f32::NEG_INFINITY;
        for v in &views {
            if v.silhouette.outputs() != outputs {
                return Err(invalid(
                    "view regressor",
                    v.silhouette.outputs().to_string(),
                    "2 x (landmarks + 13) outputs",
                ));
            }
            let ok = v.theta_rad.is_finite() && wrap_angle(v.theta_rad) == v.theta_rad && v.theta_rad > last;
            if !ok {
                return Err(invalid("view angle", v.theta_rad.to_string(), "finite, in [-π, π) and increasing"));
            }
            last = v.theta_rad;
        }
        Ok(Self { landmarks, upper, pose, views })
    }

    /// N_l, the contour landmarks of a silhouette.
    pub fn landmarks(&self) -> usize {
        self.landmarks
    }

    /// The upper-body split: landmarks `[0, a)` and `[b, N_l)` are the upper body.
    pub fn upper_split(&self) -> (usize, usize) {
        self.upper
    }

    /// Whether landmark `i` is above the 1/3-height line (the upper body).
    pub fn is_upper(&self, i: usize) -> bool {
        i < self.upper.0 || (i >= self.upper.1 && i < self.landmarks)
    }

    /// The pose regressor.
    pub fn pose_regressor(&self) -> &RbfRegressor {
        &self.pose
    }

    /// The training views in increasing θ_v.
    pub fn views(&self) -> &[ViewModel] {
        &self.views
    }

    /// Values of one silhouette: 2 x (N_l + 13).
    pub fn silhouette_len(&self) -> usize {
        2 * (self.landmarks + JOINT_COUNT)
    }

    /// The training view nearest to viewpoint `theta_rad` (around the circle).
    pub fn nearest_view(&self, theta_rad: f32) -> usize {
        let mut best = (0, f32::INFINITY);
        for (i, v) in self.views.iter().enumerate() {
            let d = wrap_angle(theta_rad - v.theta_rad).abs();
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    /// The oriented 3D pose at (µ, θ) (see the module docs for its frame).
    pub fn pose_into(&self, mu: f32, theta_rad: f32, out: &mut [[f32; 3]; JOINT_COUNT]) {
        let mut flat = [0.0f32; 3 * JOINT_COUNT];
        // The length matches by construction (checked in `new`).
        let _ = self.pose.predict_into(torus_point(mu, theta_rad), &mut flat);
        for (o, c) in out.iter_mut().zip(flat.chunks_exact(3)) {
            *o = [c[0], c[1], c[2]];
        }
    }

    /// The silhouette of view `view` at gait phase µ: (u, h) plane coordinates of the N_l landmarks
    /// then of the 13 joints, written into `out`.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a view index out of range; [`Error::OutputLength`] unless
    /// `out` holds [`Self::silhouette_len`] values.
    pub fn silhouette_into(&self, view: usize, mu: f32, out: &mut [f32]) -> Result<()> {
        let v =
            self.views.get(view).ok_or_else(|| invalid("view", view.to_string(), "the index of a training view"))?;
        v.silhouette.predict_into(torus_point(mu, v.theta_rad), out)
    }
}
