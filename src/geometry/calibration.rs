//! A calibrated scene (thesis sect. 4.2.2): the ground homography H_g, optionally the head-plane
//! homography H_h, the vertical vanishing point v_Z and the horizon, from a JSON document of
//! annotated points, validated once into a [`Calibration`].
//!
//! ```text
//! {
//!   "version": 1,
//!   "image": {"width": 768, "height": 576},
//!   "ground": [{"world": [X, Y], "image": [x, y]}, ...],     4 or more: H_g, ground metres to pixels
//!   "head_height_m": 1.7,                                     with "heads": the head plane's height
//!   "heads": [{"world": [X, Y], "image": [x, y]}, ...],      optional, 4 or more: H_h
//!   "verticals": [[[x1, y1], [x2, y2]], ...]                 optional, 2 or more image segments
//! }
//! ```
//!
//! v_Z comes from the `verticals`, or without them from the head pairs: the feet H_g(X, Y) and the
//! head H_h(X, Y) of a person at (X, Y) lie on a vertical (eqs. 4.3-4.4). The horizon is the image
//! of the ground's line at infinity, `H_g^-T (0, 0, 1)`.

use crate::error::{Error, Result};
use crate::geometry::homography::{vanishing_point, Homography};
use glam::{DVec3, Vec3Swizzles};
use serde::{Deserialize, Serialize};

/// The calibration format version this build reads and writes.
pub const CALIBRATION_VERSION: u32 = 1;

/// The most point pairs or segments a document may list (a hand-made calibration has tens).
pub const MAX_CALIBRATION_POINTS: usize = 10_000;

/// A world ground point (metres) and where it is in the image (pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointPair {
    /// Ground-plane (or head-plane) coordinates X, Y in metres.
    pub world: [f64; 2],
    /// Image x, y in pixels.
    pub image: [f64; 2],
}

/// The image size a calibration was made for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSize {
    /// Pixels.
    pub width: u32,
    /// Pixels.
    pub height: u32,
}

/// The JSON document of the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationDoc {
    /// [`CALIBRATION_VERSION`].
    pub version: u32,
    /// The image size.
    pub image: ImageSize,
    /// Ground points.
    pub ground: Vec<PointPair>,
    /// The height of the head plane, metres (needed with `heads`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head_height_m: Option<f64>,
    /// Head points: world X, Y of the person's feet, image of their head.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub heads: Vec<PointPair>,
    /// Image segments of vertical world lines.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub verticals: Vec<[[f64; 2]; 2]>,
}

/// A validated calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    doc: CalibrationDoc,
    ground: Homography,
    head: Option<(Homography, f64)>,
    vertical: Option<DVec3>,
    horizon: DVec3,
}

fn invalid(value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name: "calibration", value, expected }
}

fn pairs(points: &[PointPair]) -> Vec<([f64; 2], [f64; 2])> {
    points.iter().map(|p| (p.world, p.image)).collect()
}

impl Calibration {
    /// Reads and validates a calibration document.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] naming what is wrong: not the JSON of the module docs (unknown
    /// fields included), another version, a zero image side, more than
    /// [`MAX_CALIBRATION_POINTS`] entries, fewer than 4 ground pairs or points that do not fix a
    /// homography, head pairs without a positive `head_height_m` (or the reverse), or verticals
    /// that do not meet.
    pub fn from_json(text: &str) -> Result<Self> {
        let doc: CalibrationDoc = serde_json::from_str(text)
            .map_err(|e| invalid(e.to_string(), "the JSON calibration document of geometry::calibration"))?;
        Self::from_doc(doc)
    }

    /// Validates a document built in code.
    ///
    /// # Errors
    /// As [`Calibration::from_json`].
    pub fn from_doc(doc: CalibrationDoc) -> Result<Self> {
        if doc.version != CALIBRATION_VERSION {
            return Err(invalid(format!("version {}", doc.version), "version 1"));
        }
        if doc.image.width == 0 || doc.image.height == 0 {
            return Err(invalid(format!("{:?}", doc.image), "an image of at least 1x1 px"));
        }
        if doc.ground.len().max(doc.heads.len()).max(doc.verticals.len()) > MAX_CALIBRATION_POINTS {
            return Err(invalid("too many points".into(), "at most 10,000 pairs or segments a list"));
        }
        let ground = Homography::from_point_pairs(&pairs(&doc.ground))
            .map_err(|e| invalid(format!("ground: {e}"), "4 or more ground pairs in general position"))?;
        let head = match (doc.heads.is_empty(), doc.head_height_m) {
            (true, None) => None,
            (false, Some(h)) if h.is_finite() && h > 0.0 => {
                let hh = Homography::from_point_pairs(&pairs(&doc.heads))
                    .map_err(|e| invalid(format!("heads: {e}"), "4 or more head pairs in general position"))?;
                Some((hh, h))
            }
            (empty, h) => {
                return Err(invalid(
                    format!("{} head pairs, head_height_m {h:?}", if empty { 0 } else { doc.heads.len() }),
                    "head pairs and a positive head_height_m together, or neither",
                ))
            }
        };
        let vertical = if !doc.verticals.is_empty() {
            let segments: Vec<_> = doc.verticals.iter().map(|s| (s[0], s[1])).collect();
            Some(
                vanishing_point(&segments)
                    .map_err(|e| invalid(format!("verticals: {e}"), "2 or more verticals that meet"))?,
            )
        } else if let Some((hh, _)) = &head {
            // Feet and head of a person at each head pair's (X, Y): a vertical each.
            let segments: Vec<_> =
                doc.heads.iter().filter_map(|p| Some((ground.apply(p.world)?, hh.apply(p.world)?))).collect();
            vanishing_point(&segments).ok()
        } else {
            None
        };
        let horizon = ground.inverse().matrix().transpose() * DVec3::Z;
        let horizon = horizon / horizon.xy().length().max(f64::MIN_POSITIVE);
        Ok(Self { doc, ground, head, vertical, horizon })
    }

    /// The document it was read from.
    pub fn doc(&self) -> &CalibrationDoc {
        &self.doc
    }

    /// The document as JSON (what [`Calibration::from_json`] reads back to the same calibration).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.doc).unwrap_or_default()
    }

    /// H_g: ground metres (X, Y) to image pixels.
    pub fn ground(&self) -> &Homography {
        &self.ground
    }

    /// H_h and its height in metres, if head pairs were given.
    pub fn head(&self) -> Option<(&Homography, f64)> {
        self.head.as_ref().map(|(h, m)| (h, *m))
    }

    /// v_Z, homogeneous, if verticals or head pairs fix it.
    pub fn vertical_vanishing_point(&self) -> Option<DVec3> {
        self.vertical
    }

    /// The horizon, homogeneous `(a, b, c)` with `a x + b y + c = 0` for its pixels (a, b of unit
    /// length).
    pub fn horizon(&self) -> DVec3 {
        self.horizon
    }

    /// The image of the feet and, with a head plane, of the head of a person standing at ground
    /// point (X, Y) (eqs. 4.3-4.4); `None` for a point on or beyond the horizon.
    pub fn feet_and_head(&self, world: [f64; 2]) -> Option<([f64; 2], Option<[f64; 2]>)> {
        let feet = self.ground.apply(world)?;
        Some((feet, self.head.as_ref().and_then(|(h, _)| h.apply(world))))
    }
}

/// The 3 x 4 camera matrix of a calibrated scene, world metres (X, Y on the ground, Z up) to image
/// pixels, assembled from H_g and H_h: for a camera `P = [p1 p2 p3 p4]`, `H_g ~ [p1 p2 p4]` and
/// `H_h ~ [p1 p2 p4 + h p3]` for the head plane at height h. H_h's scale is matched to H_g's on their
/// first two columns (least squares), then `p3 = (c H_h[:, 2] - H_g[:, 2]) / h`. Signed so that the
/// ground points of the calibration have w > 0 (in front of the camera).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneCamera {
    /// Row-major 3 x 4.
    p: [[f32; 4]; 3],
    centre: [f32; 3],
}

impl SceneCamera {
    /// The camera of `calibration`, which needs its head plane.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a calibration without head pairs, or one whose planes give a
    /// camera without a finite centre.
    pub fn from_calibration(calibration: &Calibration) -> Result<Self> {
        let Some((hh, height)) = calibration.head() else {
            return Err(invalid(
                "no head plane".into(),
                "head pairs and head_height_m: the tracker needs heights in metres",
            ));
        };
        let g = calibration.ground().matrix();
        let k = hh.matrix();
        let c =
            (k.x_axis.dot(g.x_axis) + k.y_axis.dot(g.y_axis)) / (k.x_axis.length_squared() + k.y_axis.length_squared());
        let p3 = (c * k.z_axis - g.z_axis) / height;
        let mut cols = [g.x_axis, g.y_axis, p3, g.z_axis];
        // In front: the mean ground point of the document has w > 0.
        let n = calibration.doc().ground.len().max(1) as f64;
        let (mx, my) =
            calibration.doc().ground.iter().fold((0.0, 0.0), |(a, b), q| (a + q.world[0] / n, b + q.world[1] / n));
        if (cols[0] * mx + cols[1] * my + cols[3]).z < 0.0 {
            cols = cols.map(|v| -v);
        }
        // Scale to a unit norm (f32 from here on).
        let norm = cols.iter().map(|v| v.length_squared()).sum::<f64>().sqrt();
        let cols = cols.map(|v| v / norm);
        let m = glam::DMat3::from_cols(cols[0], cols[1], cols[2]);
        let centre = -(m.inverse() * cols[3]);
        if !(centre.is_finite() && m.determinant().abs() > 1e-15) {
            return Err(invalid("a degenerate camera".into(), "ground and head planes of a real camera"));
        }
        let p = std::array::from_fn(|r| std::array::from_fn(|col| cols[col][r] as f32));
        Ok(Self { p, centre: centre.as_vec3().to_array() })
    }

    /// The matrix, row-major.
    pub fn matrix(&self) -> &[[f32; 4]; 3] {
        &self.p
    }

    /// The camera centre in world metres.
    pub fn centre(&self) -> [f32; 3] {
        self.centre
    }

    /// The homogeneous image of the homogeneous world point `w`.
    pub fn apply(&self, w: [f32; 4]) -> [f32; 3] {
        std::array::from_fn(|r| self.p[r].iter().zip(&w).map(|(a, b)| a * b).sum())
    }

    /// The pixel of world point (X, Y, Z); `None` behind the camera.
    pub fn project(&self, x: f32, y: f32, z: f32) -> Option<[f32; 2]> {
        let h = self.apply([x, y, z, 1.0]);
        (h[2] > 1e-9).then(|| [h[0] / h[2], h[1] / h[2]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::{Camera, CameraOptions, Projection};
    use glam::Vec3;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    /// A surveillance camera 35° down at 15 m.
    fn camera() -> Camera {
        Camera::looking_at(&CameraOptions {
            azimuth_rad: 0.5,
            elevation_rad: 0.61,
            distance_m: 15.0,
            target: Vec3::new(1.0, 2.0, 0.0),
            projection: Projection::Perspective { focal_px: 900.0 },
            principal_point: [384.0, 288.0],
        })
        .unwrap()
    }

    fn image(c: &Camera, x: f64, y: f64, z: f64) -> [f64; 2] {
        let p = c.project(Vec3::new(x as f32, y as f32, z as f32));
        [f64::from(p.x), f64::from(p.y)]
    }

    fn doc(with_heads: bool, with_verticals: bool) -> String {
        let c = camera();
        let world = [[-2.0, -1.0], [4.0, -1.5], [3.5, 5.0], [-1.5, 4.5], [1.0, 2.0], [0.0, 3.0]];
        let pair = |w: &[f64; 2], z: f64| {
            format!(r#"{{"world": [{}, {}], "image": {:?}}}"#, w[0], w[1], image(&c, w[0], w[1], z))
        };
        let ground: Vec<String> = world.iter().map(|w| pair(w, 0.0)).collect();
        let mut extra = String::new();
        if with_heads {
            let heads: Vec<String> = world.iter().map(|w| pair(w, 1.7)).collect();
            extra += &format!(r#", "head_height_m": 1.7, "heads": [{}]"#, heads.join(", "));
        }
        if with_verticals {
            let v: Vec<String> = [[0.0, 0.0], [3.0, 1.0]]
                .iter()
                .map(|w| format!("[{:?}, {:?}]", image(&c, w[0], w[1], 0.0), image(&c, w[0], w[1], 2.5)))
                .collect();
            extra += &format!(r#", "verticals": [{}]"#, v.join(", "));
        }
        format!(
            r#"{{"version": 1, "image": {{"width": 768, "height": 576}}, "ground": [{}]{extra}}}"#,
            ground.join(", ")
        )
    }

    /// The camera matrix from H_g and H_h projects any world point, on neither plane, where the
    /// real camera does, and its centre is the camera's.
    #[test]
    fn the_scene_camera_reprojects_points_off_both_planes() {
        let c = camera();
        let cal = Calibration::from_json(&doc(true, false)).unwrap();
        let sc = SceneCamera::from_calibration(&cal).unwrap();
        for &(x, y, z) in &[(0.0, 0.0, 0.9), (3.0, -1.0, 0.3), (-1.0, 4.0, 2.2), (2.0, 2.0, 0.0)] {
            let want = image(&c, x, y, z);
            let got = sc.project(x as f32, y as f32, z as f32).unwrap();
            assert!((got[0] as f64 - want[0]).hypot(got[1] as f64 - want[1]) < 0.05, "{got:?} vs {want:?}");
        }
        let centre = Vec3::from_array(sc.centre());
        assert!((centre - c.position()).length() < 0.01, "{centre} vs {}", c.position());
        // Behind the camera: None.
        let behind = c.position() + 5.0 * (c.position() - Vec3::new(1.0, 2.0, 0.0)).normalize();
        assert!(sc.project(behind.x, behind.y, behind.z).is_none());
        // Without a head plane: a named error.
        let ground_only = Calibration::from_json(&doc(false, true)).unwrap();
        assert!(SceneCamera::from_calibration(&ground_only).is_err());
    }

    #[test]
    fn a_camera_s_calibration_maps_ground_and_heads_and_finds_v_z_and_the_horizon() {
        let c = camera();
        for (heads, verticals) in [(true, false), (false, true), (true, true)] {
            let cal = Calibration::from_json(&doc(heads, verticals)).unwrap();
            let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 0.05;
            let (feet, head) = cal.feet_and_head([2.0, 0.5]).unwrap();
            assert!(close(feet, image(&c, 2.0, 0.5, 0.0)), "{feet:?}");
            assert_eq!(head.is_some(), heads);
            if let Some(head) = head {
                assert!(close(head, image(&c, 2.0, 0.5, 1.7)), "{head:?}");
            }
            // v_Z: on the line through any foot and head.
            let v = cal.vertical_vanishing_point().unwrap();
            let l = crate::geometry::homography::line_through(image(&c, -1.0, 1.0, 0.0), image(&c, -1.0, 1.0, 1.8));
            assert!(l.normalize().dot(v.normalize()).abs() < 1e-4, "{v:?}");
            // The horizon: where far ground points in front of the camera go (10 km ahead, about
            // 0.8 px below it).
            let ahead = c.forward().truncate().normalize();
            let far = image(&c, 1.0 + 1e4 * f64::from(ahead.x), 2.0 + 1e4 * f64::from(ahead.y), 0.0);
            let h = cal.horizon();
            assert!((h.x * far[0] + h.y * far[1] + h.z).abs() < 2.0, "{h:?} misses {far:?}");
            // It writes back what it read.
            assert_eq!(Calibration::from_json(&cal.to_json()).unwrap(), cal);
        }
        assert!(Calibration::from_json(&doc(false, false)).unwrap().vertical_vanishing_point().is_none());
    }

    #[test]
    fn bad_documents_are_named_errors() {
        let good = doc(true, false);
        let bad = [
            "not json".to_string(),
            good.replace(r#""version": 1"#, r#""version": 2"#),
            good.replace(r#""width": 768"#, r#""width": 0"#),
            good.replace(r#""head_height_m": 1.7"#, r#""head_height_m": -1"#),
            good.replace(r#", "head_height_m": 1.7"#, ""),
            good.replace(r#""version": 1"#, r#""version": 1, "extra": 3"#),
            r#"{"version": 1, "image": {"width": 9, "height": 9}, "ground": [{"world": [0, 0], "image": [0, 0]}]}"#
                .into(),
            r#"{"version": 1, "image": {"width": 9, "height": 9}, "ground": [
                {"world": [0, 0], "image": [0, 0]}, {"world": [1, 1], "image": [1, 1]},
                {"world": [2, 2], "image": [2, 2]}, {"world": [3, 3], "image": [3, 3]}]}"#
                .into(),
        ];
        for text in &bad {
            let err = Calibration::from_json(text).unwrap_err();
            assert!(matches!(err, Error::InvalidOption { name: "calibration", .. }), "{text}: {err}");
        }
    }
}
