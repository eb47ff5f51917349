//! Rendered walking sequences with known trajectories, seen by a tilted surveillance camera (30-40°
//! down, as in CAVIAR), for measuring the tracker (thesis sect. 5.4, tables 5.2-5.4): the frames,
//! the ground truth per frame (ground position, θ, µ, 2D joints) and the scene's calibration
//! document, made the way a user would make one (ground and head points at 1.7 m).
//!
//! The background is a fixed synthetic street (textured ground tiles and a few posts and boxes), so
//! background subtraction has the static scene it assumes; the walker is our renderer's clothed
//! body posed along the path.

use crate::error::{Error, Result};
use crate::geometry::calibration::{CalibrationDoc, ImageSize, PointPair, CALIBRATION_VERSION};
use crate::geometry::camera::{Camera, CameraOptions, Projection};
use crate::image::GrayImage;
use crate::rng::Rng;
use crate::skeleton::JOINT_COUNT;
use crate::torus::wrap_angle;
use crate::train::body::{Body, BodyParams};
use crate::train::mocap::Pose3d;
use crate::train::render::{Light, RenderOptions, Renderer};
use glam::Vec3;

/// The scene camera and frames.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneOptions {
    /// Frame width, pixels (CAVIAR: 384).
    pub width: usize,
    /// Frame height, pixels (CAVIAR: 288).
    pub height: usize,
    /// Camera elevation, degrees down from level.
    pub elevation_deg: f32,
    /// Camera distance from the scene centre, metres.
    pub distance_m: f32,
    /// Focal length, pixels.
    pub focal_px: f32,
    /// Frames per second.
    pub fps: f32,
    /// Frames per sequence.
    pub frames: usize,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self { width: 384, height: 288, elevation_deg: 35.0, distance_m: 10.0, focal_px: 480.0, fps: 25.0, frames: 100 }
    }
}

/// A straight or curving walk: start, heading, speed, turn rate, cadence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkPath {
    /// Start on the ground, metres from the scene centre.
    pub start: [f32; 2],
    /// Initial heading (world angle of the facing direction), radians.
    pub heading_rad: f32,
    /// Speed, m/s.
    pub speed_m_s: f32,
    /// Heading change, rad/s.
    pub turn_rad_s: f32,
    /// Gait cycles per second.
    pub cadence_hz: f32,
    /// Phase at the first frame.
    pub mu0: f32,
}

/// The truth of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Ground position (under the hips), metres.
    pub ground: [f32; 2],
    /// Heading, radians.
    pub heading_rad: f32,
    /// Viewpoint θ of the camera around the person.
    pub theta: f32,
    /// Gait phase.
    pub mu: f32,
    /// The 13 joints in the frame, pixels.
    pub joints_2d: [[f32; 2]; JOINT_COUNT],
}

/// A rendered sequence.
#[derive(Debug, Clone)]
pub struct WalkScene {
    /// Gray frames.
    pub frames: Vec<GrayImage>,
    /// Truth per frame.
    pub truth: Vec<Truth>,
    /// The calibration a user would make of the scene.
    pub calibration: CalibrationDoc,
    /// The camera.
    pub camera: Camera,
}

fn invalid(name: &'static str, value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name, value, expected }
}

/// The scene camera: looking at the scene centre from azimuth 0 (on +Y), `elevation_deg` down.
pub fn scene_camera(o: &SceneOptions) -> Result<Camera> {
    Camera::looking_at(&CameraOptions {
        azimuth_rad: 0.0,
        elevation_rad: o.elevation_deg.to_radians(),
        distance_m: o.distance_m,
        target: Vec3::ZERO,
        projection: Projection::Perspective { focal_px: o.focal_px },
        principal_point: [o.width as f32 / 2.0, o.height as f32 / 2.0],
    })
}

/// The calibration document of `camera`: ground and head points (1.7 m) on a 5 x 5 grid of the
/// visible ground, rounded to a tenth of a pixel, as a careful click would give.
pub fn calibration_of(camera: &Camera, o: &SceneOptions) -> CalibrationDoc {
    let mut ground = Vec::new();
    let mut heads = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            let (x, y) = (-3.0 + 1.5 * i as f32, -3.0 + 1.5 * j as f32);
            let g = camera.project(Vec3::new(x, y, 0.0));
            let h = camera.project(Vec3::new(x, y, 1.7));
            let r = |v: f32| f64::from((v * 10.0).round() / 10.0);
            let inside = |p: &crate::geometry::camera::ImagePoint| {
                p.depth > 0.0 && p.x >= 0.0 && p.y >= 0.0 && p.x < o.width as f32 && p.y < o.height as f32
            };
            if inside(&g) {
                ground.push(PointPair { world: [f64::from(x), f64::from(y)], image: [r(g.x), r(g.y)] });
            }
            if inside(&h) {
                heads.push(PointPair { world: [f64::from(x), f64::from(y)], image: [r(h.x), r(h.y)] });
            }
        }
    }
    CalibrationDoc {
        version: CALIBRATION_VERSION,
        image: ImageSize { width: o.width as u32, height: o.height as u32 },
        ground,
        head_height_m: Some(1.7),
        heads,
        verticals: Vec::new(),
    }
}

/// The static background (an error only for a frame size [`GrayImage`] refuses): ground tiles seen through the camera (a 0.5 m pattern with a little
/// texture), a sky-ish band above the horizon and a few dark posts and boxes.
pub fn background(camera: &Camera, o: &SceneOptions, seed: u64) -> Result<GrayImage> {
    let mut rng = Rng::new(seed);
    let (w, h) = (o.width, o.height);
    let mut px = vec![0u8; w * h];
    let centre = camera.position();
    for y in 0..h {
        for x in 0..w {
            // The ray through the pixel meets the ground at Z = 0.
            let far = camera.unproject(x as f32 + 0.5, y as f32 + 0.5, 1.0);
            let d = far - centre;
            let v = if d.z < -1e-4 {
                let t = -centre.z / d.z;
                let g = centre + d * t;
                let tile = ((g.x / 0.5).floor() as i64 + (g.y / 0.5).floor() as i64).rem_euclid(2);
                let grain = (((g.x * 13.1).sin() * (g.y * 7.7).cos()) * 6.0) as i32;
                110 + 18 * tile as i32 + grain
            } else {
                170
            };
            px[y * w + x] = v.clamp(0, 255) as u8;
        }
    }
    // Posts and boxes.
    for _ in 0..6 {
        let (bx, by) = (rng.range(0.0, w as f32) as usize, rng.range(0.0, h as f32 * 0.8) as usize);
        let (bw, bh) = (rng.range(4.0, 20.0) as usize, rng.range(10.0, 50.0) as usize);
        let shade = rng.range(40.0, 90.0) as u8;
        for y in by..(by + bh).min(h) {
            for x in bx..(bx + bw).min(w) {
                px[y * w + x] = shade;
            }
        }
    }
    GrayImage::from_vec(w, h, px)
}

/// The canonical pose at phase µ of `cycle` (linear between samples).
fn pose_at(cycle: &[Pose3d], mu: f32) -> Pose3d {
    let n = cycle.len();
    let t = mu.rem_euclid(1.0) * n as f32;
    let i = (t as usize).min(n - 1);
    let f = t - i as f32;
    let (a, b) = (&cycle[i], &cycle[(i + 1) % n]);
    std::array::from_fn(|j| std::array::from_fn(|d| a[j][d] + f * (b[j][d] - a[j][d])))
}

/// Renders `path` walked by `body` in the gait of `cycle` (canonical poses, head top as the head
/// joint), `seed` choosing the background.
///
/// # Errors
/// [`Error::InvalidOption`] for an empty cycle or bad options; render errors.
pub fn render_walk(
    cycle: &[Pose3d],
    body_params: &BodyParams,
    path: &WalkPath,
    o: &SceneOptions,
    seed: u64,
) -> Result<WalkScene> {
    if cycle.len() < 2 || o.frames == 0 || !(o.fps.is_finite() && o.fps > 0.0) {
        return Err(invalid(
            "walk",
            format!("{} poses, {o:?}", cycle.len()),
            "a cycle and 1+ frames at a positive fps",
        ));
    }
    let camera = scene_camera(o)?;
    let bg = background(&camera, o, seed)?;
    let mut renderer = Renderer::new(RenderOptions { width: o.width, height: o.height, supersample: 2 })?;
    let light = Light::standard();
    let mut frames = Vec::with_capacity(o.frames);
    let mut truth = Vec::with_capacity(o.frames);
    let (mut x, mut y) = (path.start[0], path.start[1]);
    let dt = 1.0 / o.fps;
    for k in 0..o.frames {
        let t = k as f32 * dt;
        let heading = path.heading_rad + path.turn_rad_s * t;
        if k > 0 {
            let mid = heading - 0.5 * path.turn_rad_s * dt;
            x += path.speed_m_s * dt * mid.cos();
            y += path.speed_m_s * dt * mid.sin();
        }
        let mu = (path.mu0 + path.cadence_hz * t).rem_euclid(1.0);
        let canonical = pose_at(cycle, mu);
        let (s, c) = (heading - std::f32::consts::FRAC_PI_2).sin_cos();
        let pose: Pose3d = canonical.map(|[px, py, pz]| [c * px - s * py + x, s * px + c * py + y, pz]);
        let body = Body::new(&pose, body_params)?;
        let r = renderer.render(&body, &camera, &light);
        let mut gray = bg.clone();
        for (i, g) in gray.data_mut().iter_mut().enumerate() {
            let a = f32::from(r.rgba[4 * i + 3]) / 255.0;
            if a > 0.0 {
                let luma = 0.299 * f32::from(r.rgba[4 * i])
                    + 0.587 * f32::from(r.rgba[4 * i + 1])
                    + 0.114 * f32::from(r.rgba[4 * i + 2]);
                *g = (a * luma + (1.0 - a) * f32::from(*g)).round().clamp(0.0, 255.0) as u8;
            }
        }
        frames.push(gray);
        let cam = camera.position();
        let theta = wrap_angle((cam.y - y).atan2(cam.x - x) - heading);
        truth.push(Truth { ground: [x, y], heading_rad: heading, theta, mu, joints_2d: r.joints });
    }
    Ok(WalkScene { frames, truth, calibration: calibration_of(&camera, o), camera })
}

/// The standard test paths, six walks of 4 s through the scene: across both ways, towards and away
/// from the camera, diagonally, and a turning walk.
pub fn standard_paths() -> Vec<WalkPath> {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let walk = |start: [f32; 2], heading_rad: f32, turn_rad_s: f32, mu0: f32| WalkPath {
        start,
        heading_rad,
        speed_m_s: 1.2,
        turn_rad_s,
        cadence_hz: 0.9,
        mu0,
    };
    vec![
        walk([-2.4, 0.5], 0.0, 0.0, 0.0),
        walk([2.4, -0.5], PI, 0.0, 0.3),
        walk([0.3, 2.0], -FRAC_PI_2, 0.0, 0.6),
        walk([-0.3, -2.5], FRAC_PI_2, 0.0, 0.1),
        walk([-2.0, -2.0], FRAC_PI_4, 0.0, 0.8),
        walk([-2.0, 1.5], -0.3, -0.6, 0.45),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_walk_is_rendered_with_consistent_truth_and_calibration() {
        let cycle: Vec<Pose3d> = (0..20).map(|k| crate::train::body::walking_pose(k as f32 / 20.0, 1.75)).collect();
        let o = SceneOptions { frames: 5, ..SceneOptions::default() };
        let path = standard_paths()[0];
        let scene = render_walk(&cycle, &BodyParams::average(), &path, &o, 3).unwrap();
        assert_eq!(scene.frames.len(), 5);
        // Walking along +X at 1.2 m/s: 4 steps of 0.048 m.
        let moved = scene.truth[4].ground[0] - scene.truth[0].ground[0];
        assert!((moved - 4.0 * 1.2 / 25.0).abs() < 1e-4, "{moved}");
        // Seen from the side: the camera is on +Y, the person faces +X, so it sees their left
        // (θ = π/2).
        // (the camera is 2.4 m to the side of straight ahead: atan(2.4 / 7.7) off.)
        assert!((scene.truth[0].theta - std::f32::consts::FRAC_PI_2 + 0.30).abs() < 0.02, "{}", scene.truth[0].theta);
        // The calibration recovers the camera.
        let cal = crate::geometry::calibration::Calibration::from_doc(scene.calibration.clone()).unwrap();
        let sc = crate::geometry::calibration::SceneCamera::from_calibration(&cal).unwrap();
        let p = scene.camera.project(Vec3::new(0.5, 0.5, 1.0));
        let q = sc.project(0.5, 0.5, 1.0).unwrap();
        assert!((p.x - q[0]).hypot(p.y - q[1]) < 0.5, "{p:?} vs {q:?}");
        // The person changes the frame where the truth says they are.
        let feet = sc.project(scene.truth[2].ground[0], scene.truth[2].ground[1], 0.9).unwrap();
        let bg = background(&scene.camera, &o, 3).unwrap();
        let (x, y) = (feet[0] as usize, feet[1] as usize);
        let changed = (y - 3..y + 3).any(|yy| (x - 3..x + 3).any(|xx| scene.frames[2].get(xx, yy) != bg.get(xx, yy)));
        assert!(changed);
    }
}
