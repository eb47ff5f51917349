//! Plane-to-image geometry for calibrated scenes (thesis sect. 4.2-4.3, appendix A): homographies
//! estimated from point pairs, vanishing points and the horizon from image lines, and the
//! projection of one view of a vertical plane onto another, `P = H_{I2←Π} (H_{I1←Π})^-1` with
//! `H_{I←Π} = [β v_G  α v_Z  o]` (eqs. 4.5-4.7).
//!
//! Points are image pixels (x right, y down) or plane coordinates in metres; homogeneous vectors
//! are [`DVec3`]. Everything is `f64`: calibration is done once per scene, and a homography from
//! pixel coordinates of hundreds squares them.
//!
//! **The scales α and β** (appendix A, whose text is missing). For a vertical plane Π with origin
//! o on the ground, horizontal unit direction G along the ground and Z up, a plane point (X, Z) in
//! metres images at `x ~ X β v_G + Z α v_Z + o`, where v_G and v_Z are the vanishing points of G
//! and Z, and o the image of the origin, each up to its own scale. Both scales follow from one
//! known point each: the head at height h above the origin (`x_H ~ h α v_Z + o`) and a ground point
//! one metre along G (which the ground homography H_g gives). Each is the least-squares solution
//! of `x × (s k v + o) = 0` for the one unknown s ([`axis_scale`]).

use crate::error::{Error, Result};
use glam::{DMat3, DVec3};

/// A validated plane-to-plane homography: a finite, non-singular 3x3 matrix acting on homogeneous
/// column vectors, scaled to unit Frobenius norm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    m: DMat3,
}

fn invalid(name: &'static str, value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name, value, expected }
}

/// The Frobenius norm of `m`.
fn norm(m: &DMat3) -> f64 {
    m.to_cols_array().iter().map(|v| v * v).sum::<f64>().sqrt()
}

impl Homography {
    /// The homography of matrix `m` (columns as in [`DMat3`]).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a value that is not finite or a singular matrix.
    pub fn from_matrix(m: DMat3) -> Result<Self> {
        let n = norm(&m);
        if !m.is_finite() || n == 0.0 {
            return Err(invalid("homography", format!("{m:?}"), "a finite, non-zero 3x3 matrix"));
        }
        let m = m * (1.0 / n);
        // Unit norm: a determinant this small means rank 2 or less to working precision.
        if m.determinant().abs() < 1e-12 {
            return Err(invalid("homography", format!("{m:?}"), "a non-singular matrix"));
        }
        Ok(Self { m })
    }

    /// The least-squares homography taking each `pairs[i].0` to `pairs[i].1` (normalised DLT,
    /// Hartley and Zisserman alg. 4.2): both point sets moved to their centroid and scaled to a mean
    /// distance of √2, the 2N x 9 system solved by the eigenvector of its normal matrix with the
    /// smallest eigenvalue, then the normalisation undone.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for fewer than 4 pairs, a coordinate that is not finite, or a
    /// degenerate configuration (three of four points on a line, all points on a line): one
    /// without a unique solution.
    pub fn from_point_pairs(pairs: &[([f64; 2], [f64; 2])]) -> Result<Self> {
        if pairs.len() < 4 {
            return Err(invalid("point pairs", pairs.len().to_string(), "at least 4 pairs of points"));
        }
        if pairs.iter().any(|(a, b)| !(a[0].is_finite() && a[1].is_finite() && b[0].is_finite() && b[1].is_finite())) {
            return Err(invalid("point pairs", "a coordinate that is not finite".into(), "finite coordinates"));
        }
        let degenerate =
            || invalid("point pairs", format!("{pairs:?}"), "points in general position (no 3 of 4 on a line)");
        let (ta, tb) = (
            normalising(pairs.iter().map(|p| p.0)).ok_or_else(degenerate)?,
            normalising(pairs.iter().map(|p| p.1)).ok_or_else(degenerate)?,
        );
        // The normal matrix AᵀA of the DLT rows, accumulated pair by pair.
        let mut ata = [[0.0f64; 9]; 9];
        for (a, b) in pairs {
            let p = ta * DVec3::new(a[0], a[1], 1.0);
            let q = tb * DVec3::new(b[0], b[1], 1.0);
            let (x, y, w) = (p.x, p.y, p.z);
            let (u, v, s) = (q.x, q.y, q.z);
            let rows = [
                [0.0, 0.0, 0.0, -s * x, -s * y, -s * w, v * x, v * y, v * w],
                [s * x, s * y, s * w, 0.0, 0.0, 0.0, -u * x, -u * y, -u * w],
            ];
            for r in &rows {
                for i in 0..9 {
                    for j in 0..9 {
                        ata[i][j] += r[i] * r[j];
                    }
                }
            }
        }
        let (values, vectors) = symmetric_eigen(ata);
        // Eigenvalues ascending: a unique solution needs the second smallest well above zero.
        let scale = values[8].max(f64::MIN_POSITIVE);
        if values[1] / scale < 1e-10 {
            return Err(degenerate());
        }
        let h = vectors[0];
        // Row-major h to glam's column-major matrix.
        let hn =
            DMat3::from_cols(DVec3::new(h[0], h[3], h[6]), DVec3::new(h[1], h[4], h[7]), DVec3::new(h[2], h[5], h[8]));
        Self::from_matrix(tb.inverse() * hn * ta).map_err(|_| degenerate())
    }

    /// The matrix, at unit Frobenius norm.
    pub fn matrix(&self) -> DMat3 {
        self.m
    }

    /// The image of homogeneous point `p`.
    pub fn apply_homogeneous(&self, p: DVec3) -> DVec3 {
        self.m * p
    }

    /// The image of point `p`, or `None` if it maps to infinity (on the line the homography sends
    /// there, e.g. the horizon of a ground plane).
    pub fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let q = self.m * DVec3::new(p[0], p[1], 1.0);
        (q.z.abs() > 1e-12 * (q.x.abs() + q.y.abs()).max(1.0)).then(|| [q.x / q.z, q.y / q.z])
    }

    /// The inverse homography (a validated homography is non-singular).
    pub fn inverse(&self) -> Self {
        let inv = self.m.inverse();
        Self { m: inv * (1.0 / norm(&inv)) }
    }

    /// `next ∘ self`: `self` first, then `next`.
    pub fn then(&self, next: &Homography) -> Self {
        let m = next.m * self.m;
        Self { m: m * (1.0 / norm(&m)) }
    }

    /// `H_{I←Π} = [β v_G  α v_Z  o]` of a vertical plane (eq. 4.7): plane coordinates (X along the
    /// ground, Z up, metres) to image pixels, from the plane's horizontal and vertical vanishing
    /// points, their scales ([`axis_scale`]) and the image `origin` of the plane's ground origin.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for values that are not finite or a singular result (the vanishing
    /// points and the origin on one line).
    pub fn vertical_plane(v_g: DVec3, beta: f64, v_z: DVec3, alpha: f64, origin: [f64; 2]) -> Result<Self> {
        Self::from_matrix(DMat3::from_cols(v_g * beta, v_z * alpha, DVec3::new(origin[0], origin[1], 1.0)))
    }

    /// The projection through a vertical plane seen in two images (eq. 4.5): with `from` =
    /// `H_{I1←Π}` and `to` = `H_{I2←Π}`, the homography `P = H_{I2←Π} (H_{I1←Π})^-1` taking the
    /// plane's points in image 1 to image 2.
    pub fn through_plane(from: &Homography, to: &Homography) -> Self {
        from.inverse().then(to)
    }
}

/// The similarity that moves `points` to their centroid and scales them to a mean distance of √2
/// from it, or `None` if they all coincide.
fn normalising(points: impl Iterator<Item = [f64; 2]> + Clone) -> Option<DMat3> {
    let n = points.clone().count() as f64;
    let (cx, cy) = points.clone().fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let mean = points.map(|p| ((p[0] - cx).powi(2) + (p[1] - cy).powi(2)).sqrt()).sum::<f64>() / n;
    if mean.is_nan() || mean <= 1e-12 {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean;
    Some(DMat3::from_cols(DVec3::new(s, 0.0, 0.0), DVec3::new(0.0, s, 0.0), DVec3::new(-s * cx, -s * cy, 1.0)))
}

/// Eigenvalues (ascending) and unit eigenvectors of a symmetric N x N matrix, by cyclic Jacobi
/// rotations (exact enough for these sizes in a few sweeps, and with no failure mode on symmetric
/// input).
fn symmetric_eigen<const N: usize>(mut a: [[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    let mut v = [[0.0f64; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..100 {
        let off: f64 = (0..N)
            .flat_map(|i| (0..N).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        let diag: f64 = (0..N).map(|i| a[i][i] * a[i][i]).sum();
        if off <= 1e-30 * diag.max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..N - 1 {
            for q in p + 1..N {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                // signum(0) is 1: equal diagonals rotate by 45°.
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (row_p, row_q) = (a[p], a[q]);
                for (k, (apk, aqk)) in row_p.iter().zip(row_q.iter()).enumerate() {
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let (vkp, vkq) = (row[p], row[q]);
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let values = order.map(|i| a[i][i]);
    let vectors = order.map(|i| std::array::from_fn(|k| v[k][i]));
    (values, vectors)
}

/// The homogeneous line through image points `p` and `q`.
pub fn line_through(p: [f64; 2], q: [f64; 2]) -> DVec3 {
    DVec3::new(p[0], p[1], 1.0).cross(DVec3::new(q[0], q[1], 1.0))
}

/// The least-squares common point of image segments that are images of parallel world lines (each
/// given by two points on it): the unit vector v minimising Σ (l̂ᵢ · v)² over the unit-normalised
/// lines l̂ᵢ, i.e. the eigenvector of Σ l̂ᵢ l̂ᵢᵀ with the smallest eigenvalue. A point at infinity
/// (parallel image lines) has z = 0.
///
/// # Errors
/// [`Error::InvalidOption`] for fewer than 2 segments, a coordinate that is not finite, a segment
/// of coincident points, or lines that are all one line.
pub fn vanishing_point(segments: &[([f64; 2], [f64; 2])]) -> Result<DVec3> {
    if segments.len() < 2 {
        return Err(invalid("segments", segments.len().to_string(), "at least 2 image segments"));
    }
    let mut m = DMat3::ZERO;
    for (p, q) in segments {
        let l = line_through(*p, *q);
        let n = l.length();
        if !n.is_finite() || (p[0] - q[0]).hypot(p[1] - q[1]) < 1e-9 {
            return Err(invalid("segments", format!("{p:?} to {q:?}"), "two distinct, finite points a segment"));
        }
        let l = l / n;
        m += DMat3::from_cols(l * l.x, l * l.y, l * l.z);
    }
    let a: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| m.col(j)[i]));
    let (values, vectors) = symmetric_eigen(a);
    if values[1] <= 1e-12 * values[2].max(f64::MIN_POSITIVE) {
        return Err(invalid("segments", format!("{segments:?}"), "at least two different lines"));
    }
    let v = DVec3::new(vectors[0][0], vectors[0][1], vectors[0][2]);
    Ok(v / v.length())
}

/// The horizon (the ground's vanishing line) through two horizontal vanishing points.
///
/// # Errors
/// [`Error::InvalidOption`] if the two points coincide or are not finite.
pub fn horizon(v1: DVec3, v2: DVec3) -> Result<DVec3> {
    let l = v1.normalize_or_zero().cross(v2.normalize_or_zero());
    if !l.is_finite() || l.length() < 1e-12 {
        return Err(invalid("vanishing points", format!("{v1:?}, {v2:?}"), "two distinct, finite points"));
    }
    Ok(l / l.length())
}

/// The scale s of vanishing point `v` such that a point at `length` metres from the plane origin
/// along that axis images at `x ~ length · s · v + o` (the module docs): the least-squares solution
/// of `x × (length s v + o) = 0`, with `o` the image of the origin and `x` that of the point.
///
/// # Errors
/// [`Error::InvalidOption`] for a length that is not positive, values that are not finite, or an
/// `x` on the line through `o` and `v` at infinity from both (no solution).
pub fn axis_scale(v: DVec3, origin: [f64; 2], point: [f64; 2], length: f64) -> Result<f64> {
    if !(length.is_finite() && length > 0.0 && v.is_finite()) {
        return Err(invalid(
            "length",
            length.to_string(),
            "a positive, finite length in metres and a finite vanishing point",
        ));
    }
    let x = DVec3::new(point[0], point[1], 1.0);
    let o = DVec3::new(origin[0], origin[1], 1.0);
    let a = x.cross(v * length);
    let b = x.cross(o);
    let aa = a.length_squared();
    if aa.is_nan() || aa <= 1e-18 || !b.is_finite() {
        return Err(invalid(
            "point",
            format!("{point:?}"),
            "a point off the line through the origin and the vanishing point",
        ));
    }
    Ok(-a.dot(b) / aa)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::{Camera, CameraOptions, Projection};
    use crate::rng::Rng;
    use glam::Vec3;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    fn known() -> Homography {
        Homography::from_matrix(DMat3::from_cols(
            DVec3::new(1.2, 0.1, 0.0004),
            DVec3::new(-0.3, 0.9, 0.0011),
            DVec3::new(40.0, 25.0, 1.0),
        ))
        .unwrap()
    }

    fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
        (a[0] - b[0]).hypot(a[1] - b[1]) <= tol
    }

    #[test]
    fn a_known_homography_is_recovered_from_exact_and_from_noisy_points() {
        let h = known();
        let grid: Vec<[f64; 2]> =
            (0..6).flat_map(|i| (0..5).map(move |j| [i as f64 * 100.0, j as f64 * 80.0])).collect();
        // Four exact points: exact.
        let four: Vec<_> =
            [[0.0, 0.0], [500.0, 0.0], [500.0, 320.0], [0.0, 320.0]].map(|p| (p, h.apply(p).unwrap())).to_vec();
        let e = Homography::from_point_pairs(&four).unwrap();
        for p in &grid {
            assert!(close(e.apply(*p).unwrap(), h.apply(*p).unwrap(), 1e-6), "{p:?}");
        }
        // Thirty points with 0.5 px of Gaussian noise: within a pixel everywhere on the grid.
        let mut rng = Rng::new(5);
        let noisy: Vec<_> = grid
            .iter()
            .map(|&p| {
                let q = h.apply(p).unwrap();
                (p, [q[0] + 0.5 * f64::from(rng.normal()), q[1] + 0.5 * f64::from(rng.normal())])
            })
            .collect();
        let e = Homography::from_point_pairs(&noisy).unwrap();
        let worst = grid.iter().map(|p| {
            let (a, b) = (e.apply(*p).unwrap(), h.apply(*p).unwrap());
            (a[0] - b[0]).hypot(a[1] - b[1])
        });
        let worst = worst.fold(0.0f64, f64::max);
        assert!(worst < 1.0, "worst error {worst} px");
        // The inverse undoes it, and composing with it is the identity.
        let back = e.inverse();
        assert!(close(back.apply(e.apply([123.0, 45.0]).unwrap()).unwrap(), [123.0, 45.0], 1e-6));
        let id = e.then(&back).matrix();
        assert!((id * (1.0 / id.col(2).z) - DMat3::IDENTITY).to_cols_array().iter().all(|v| v.abs() < 1e-9));
    }

    #[test]
    fn too_few_degenerate_or_non_finite_points_are_errors() {
        let h = known();
        let pair = |p: [f64; 2]| (p, h.apply(p).unwrap());
        assert!(Homography::from_point_pairs(&[pair([0.0, 0.0]), pair([1.0, 0.0]), pair([0.0, 1.0])]).is_err());
        // Three of four on a line.
        let collinear = [pair([0.0, 0.0]), pair([1.0, 1.0]), pair([2.0, 2.0]), pair([5.0, 0.0])];
        assert!(matches!(Homography::from_point_pairs(&collinear), Err(Error::InvalidOption { .. })));
        let same = [pair([3.0, 3.0]); 5];
        assert!(Homography::from_point_pairs(&same).is_err());
        let mut nan = [pair([0.0, 0.0]), pair([1.0, 0.0]), pair([1.0, 1.0]), pair([0.0, 1.0])];
        nan[2].1[0] = f64::NAN;
        assert!(Homography::from_point_pairs(&nan).is_err());
        assert!(Homography::from_matrix(DMat3::ZERO).is_err());
        assert!(Homography::from_matrix(DMat3::from_cols(DVec3::X, DVec3::X, DVec3::Z)).is_err());
        assert!(
            Homography::from_matrix(DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::new(0.0, f64::INFINITY, 1.0))).is_err()
        );
        assert!(vanishing_point(&[([0.0, 0.0], [1.0, 1.0])]).is_err());
        assert!(vanishing_point(&[([0.0, 0.0], [1.0, 1.0]), ([2.0, 2.0], [3.0, 3.0])]).is_err());
        assert!(vanishing_point(&[([0.0, 0.0], [0.0, 0.0]), ([2.0, 2.0], [3.0, 1.0])]).is_err());
        assert!(horizon(DVec3::X, DVec3::X * 2.0).is_err());
        assert!(axis_scale(DVec3::Y, [0.0, 0.0], [0.0, 5.0], 0.0).is_err());
    }

    /// A camera looking down at 35° at a scene 12 m away, 800 px focal length.
    fn tilted(azimuth: f32, elevation: f32) -> Camera {
        Camera::looking_at(&CameraOptions {
            azimuth_rad: azimuth,
            elevation_rad: elevation,
            distance_m: 12.0,
            target: Vec3::new(0.0, 0.0, 0.9),
            projection: Projection::Perspective { focal_px: 800.0 },
            principal_point: [320.0, 240.0],
        })
        .unwrap()
    }

    fn image(c: &Camera, p: Vec3) -> [f64; 2] {
        let q = c.project(p);
        [f64::from(q.x), f64::from(q.y)]
    }

    /// The homogeneous vanishing point of world direction `d` in camera `c`, from two far points.
    fn vp_of(c: &Camera, d: Vec3) -> DVec3 {
        let segs: Vec<_> = [Vec3::new(-2.0, 1.0, 0.0), Vec3::new(2.0, -1.5, 0.0), Vec3::new(0.5, 2.5, 0.3)]
            .iter()
            .map(|&p| (image(c, p), image(c, p + d * 1.5)))
            .collect();
        vanishing_point(&segs).unwrap()
    }

    #[test]
    fn vertical_lines_meet_at_the_vertical_vanishing_point_and_level_ones_on_the_horizon() {
        let c = tilted(0.4, 0.6);
        let v_z = vp_of(&c, Vec3::Z);
        // Looking down: the vertical vanishing point is below the image, right under the
        // principal point's column for a camera without roll... and every vertical through a
        // ground point passes through it.
        assert!(v_z.z.abs() > 1e-9 && v_z.y / v_z.z > 240.0, "{v_z:?}");
        for p in [Vec3::new(3.0, -1.0, 0.0), Vec3::new(-4.0, 2.0, 0.0)] {
            let l = line_through(image(&c, p), image(&c, p + Vec3::Z * 1.8));
            assert!(l.normalize().dot(v_z).abs() < 1e-5, "{l:?} misses {v_z:?}");
        }
        // Two level directions span the horizon, which the image of any level direction lies on.
        let h = horizon(vp_of(&c, Vec3::X), vp_of(&c, Vec3::Y)).unwrap();
        let v = vp_of(&c, Vec3::new(1.0, 1.0, 0.0).normalize());
        assert!(h.dot(v).abs() < 1e-5, "{h:?} {v:?}");
    }

    #[test]
    fn the_vertical_plane_projection_maps_one_view_of_the_plane_onto_another() {
        // A training view (a level camera at azimuth θ_v) and a surveillance view 35° down, 20°
        // of azimuth away (the tracker uses the nearest of 8 training views, at most 22.5° off),
        // of the vertical plane (θ_v, 0) through the body: facing the training camera, along its
        // right-hand direction G.
        let theta_v = 0.3f32;
        let (train, scene) = (tilted(theta_v, 0.0), tilted(theta_v + 0.35, 0.61));
        let g = Vec3::new(theta_v.cos(), theta_v.sin(), 0.0);
        let plane_h = |c: &Camera| {
            let (v_g, v_z) = (vp_of(c, g), vp_of(c, Vec3::Z));
            let o = image(c, Vec3::ZERO);
            let alpha = axis_scale(v_z, o, image(c, Vec3::Z * 1.75), 1.75).unwrap();
            let beta = axis_scale(v_g, o, image(c, g), 1.0).unwrap();
            Homography::vertical_plane(v_g, beta, v_z, alpha, o).unwrap()
        };
        let (h1, h2) = (plane_h(&train), plane_h(&scene));
        // H_{I←Π} itself maps plane metres to the image.
        let on_plane = |x: f32, z: f32| g * x + Vec3::Z * z;
        assert!(close(h2.apply([0.4, 1.2]).unwrap(), image(&scene, on_plane(0.4, 1.2)), 0.05));
        let p = Homography::through_plane(&h1, &h2);
        for (x, z) in [(0.0, 0.0), (0.3, 1.7), (-0.25, 0.9), (0.2, 0.1), (-0.4, 1.4)] {
            let q = on_plane(x, z);
            let got = p.apply(image(&train, q)).unwrap();
            assert!(close(got, image(&scene, q), 0.05), "({x}, {z}): {got:?} vs {:?}", image(&scene, q));
        }
        // A body's points off the plane land where parallax puts them: d metres off the plane move by
        // about d · sqrt(sin²Δθ + sin²φ) between the views (20° of azimuth, 35° of elevation), the
        // approximation the tracker makes for a person's silhouette (a 1.75 m person is about
        // 95 px tall here; 10 cm off the plane is about 4 px).
        let height = image(&scene, Vec3::ZERO)[1] - image(&scene, Vec3::Z * 1.75)[1];
        let normal = Vec3::Z.cross(g);
        for (x, z, d) in [(0.1, 1.6, 0.1), (-0.2, 1.0, -0.15), (0.15, 0.3, 0.12)] {
            let q = on_plane(x, z) + normal * d;
            let got = p.apply(image(&train, q)).unwrap();
            let err = (got[0] - image(&scene, q)[0]).hypot(got[1] - image(&scene, q)[1]);
            let parallax_m = f64::from(d).abs() * (0.35f64.sin().powi(2) + 0.61f64.sin().powi(2)).sqrt();
            assert!(
                err < 1.5 * parallax_m / 1.75 * height,
                "off-plane point ({x}, {z}, {d}): {err} px of a {height} px person"
            );
        }
    }
}
