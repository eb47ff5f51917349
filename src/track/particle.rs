//! The calibrated particle filter of thesis ch. 5: each person's state χ = [X, Y, θ, µ] (ground
//! position in metres, viewpoint and gait phase, eq. 5.6, plus the phase rate µ̇ of eq. 5.12) is
//! tracked by N weighted particles, each scored by projecting the silhouette that the torus model
//! ([`TorusModel`]) regresses for its (µ, θ) into the frame and matching it with the image
//! evidence ([`Evidence`]).
//!
//! # Dynamics (eqs. 5.11-5.13)
//!
//! Per step of δ reference frames (δ = Δt / [`ParticleOptions::reference_dt_s`], 1 at the
//! thesis's 25 fps), with every noise's deviation scaled by √δ (a random walk):
//!
//! ```text
//!   θ ← θ + n_θ                          σ_θ = π/10
//!   µ ← µ + δ µ̇ + n_µ,  µ̇ ← µ̇ + n_µ̇       σ_µ = 0.075, σ_µ̇ = 0.0125 (µ̇ in cycles per reference frame)
//!   [X, Y] ← [X, Y] + n_V V + [n_X, n_Y]  σ_V = 10 cm, σ_XY = 1 cm
//! ```
//!
//! V is the unit facing direction: the person's heading ψ follows from θ and the direction c from
//! the person to the camera on the ground, ψ = ∠c − θ ([`crate::geometry::camera`]'s θ is the
//! camera's azimuth around the person). n_V has zero mean, as in the thesis: particles spread along
//! the facing direction, both ways.
//!
//! # Alignment (sect. 4.3, eq. 4.24)
//!
//! The silhouette of the training view θ_v nearest to θ lives on the vertical plane Π through
//! (X, Y) whose horizontal direction G is the training camera's right vector turned into the scene:
//! G = (−sin(ψ + θ_v), cos(ψ + θ_v)). [`Alignment::Homography`] maps its plane points (u, h) with
//! `H_{I←Π} = [P(G, 0, 0)  P(0, 0, 1, 0)  P(X, Y, 0, 1)]` (eq. 4.5, the scales resolved by the
//! camera matrix P of [`SceneCamera`]); [`Alignment::Similarity`] maps them with the similarity that
//! takes the model's feet and head to the images of (X, Y, 0) and (X, Y, h_head): no perspective,
//! no turn of the plane.
//!
//! # Likelihood (sect. 5.3.3; the text is missing, this is our reading)
//!
//! With the projected landmarks x_l, the person's image height H and outward normals n_l:
//!
//! ```text
//!   d_edge = mean_l min(DT(x_l), 0.1 H) / H          (chamfer distance to the edges)
//!   d_fg   = 1 − mean_l ([x_l − δ n_l is foreground] + [x_l + δ n_l is not]) / 2,  δ = 0.04 H
//!   p(I | χ) ∝ exp(−d_edge / λ_edge − d_fg / λ_fg)     (a Laplacian over the distance)
//! ```
//!
//! Landmarks outside the frame count as far from every edge and disagreeing with the mask.
//! Particles whose feet are behind the camera, outside the frame, or outside the valid ground
//! polygon get zero likelihood (sect. 5.4.1). While a person stands still only the upper-body
//! landmarks are matched, and when they start again θ and µ are re-drawn over the whole torus.
//!
//! # Estimates (sect. 5.4.2)
//!
//! Monte Carlo mean (circular means for θ and µ), MAP (the heaviest particle), Viterbi (the end of
//! the best path through the particle sets so far, scored by transition densities and likelihoods,
//! online) and the weighted sum around the Viterbi estimate (the particles within 0.3 m and π/8 of
//! it, by weight).
//!
//! # Several people (sect. 5.3.4)
//!
//! Each person's particles are re-weighted by `1 − 0.9 exp(−d² / 2σ_o²)` for the distance d to
//! every other person's last Monte Carlo estimate, so two filters do not settle on one person.

use crate::error::{Error, Result};
use crate::geometry::calibration::SceneCamera;
use crate::image::GrayImage;
use crate::rng::Rng;
use crate::skeleton::JOINT_COUNT;
use crate::torus::wrap_angle;
use crate::track::evidence::{Evidence, EvidenceOptions};
use crate::track::torus_model::TorusModel;
use std::f32::consts::{PI, TAU};

/// The most particles per person.
pub const MAX_PARTICLES: usize = 20_000;

/// The most people tracked at once.
pub const MAX_PEOPLE: usize = 32;

/// How landmarks are mapped from a training view into the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alignment {
    /// The vertical-plane homography (eq. 4.5).
    Homography,
    /// The similarity from the head and feet points (eq. 4.24).
    Similarity,
}

/// Which state estimate a person's reported pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// The weighted mean of the particles.
    MonteCarlo,
    /// The heaviest particle.
    Map,
    /// The end of the best path through the particle sets.
    Viterbi,
    /// The weighted mean of the particles near the Viterbi estimate.
    ViterbiWeighted,
}

impl Estimator {
    /// All four, in the thesis's table order.
    pub const ALL: [Estimator; 4] =
        [Estimator::MonteCarlo, Estimator::Map, Estimator::Viterbi, Estimator::ViterbiWeighted];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::MonteCarlo => "MC mean",
            Estimator::Map => "MAP",
            Estimator::Viterbi => "Viterbi",
            Estimator::ViterbiWeighted => "Viterbi weighted",
        }
    }
}

/// Settings of [`ParticleTracker`]; [`Default`] gives the thesis's values.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleOptions {
    /// Particles per person N.
    pub particles: usize,
    /// σ_θ, radians per reference frame.
    pub sigma_theta: f32,
    /// σ_µ, cycles per reference frame.
    pub sigma_mu: f32,
    /// σ_µ̇, cycles per reference frame per reference frame.
    pub sigma_mu_rate: f32,
    /// σ_XY, metres.
    pub sigma_xy_m: f32,
    /// σ_V, metres along the facing direction.
    pub sigma_v_m: f32,
    /// In the image plane: the deviation of the scale's logarithm per reference frame.
    pub sigma_log_scale: f32,
    /// The reference frame interval, seconds (1/25: CAVIAR's).
    pub reference_dt_s: f32,
    /// Landmark alignment.
    pub alignment: Alignment,
    /// The estimator the reported pose uses.
    pub estimator: Estimator,
    /// Compute the Viterbi estimates (O(N²) a frame; needed by the two Viterbi estimators).
    pub viterbi: bool,
    /// λ_edge of the likelihood.
    pub lambda_edge: f32,
    /// λ_fg of the likelihood.
    pub lambda_fg: f32,
    /// σ_o of the occupancy re-weighting, metres.
    pub occupancy_sigma_m: f32,
    /// Valid ground as a polygon of (X, Y) metres; empty: everywhere the feet are in the frame.
    pub valid_ground: Vec<[f32; 2]>,
    /// Ground speed under which a person counts as standing, m/s.
    pub still_speed_m_s: f32,
    /// The background subtraction and edges.
    pub evidence: EvidenceOptions,
    /// Seed of the filter's random draws.
    pub seed: u64,
}

impl Default for ParticleOptions {
    fn default() -> Self {
        Self {
            particles: 500,
            sigma_theta: PI / 10.0,
            sigma_mu: 0.075,
            sigma_mu_rate: 0.0125,
            sigma_xy_m: 0.01,
            sigma_v_m: 0.10,
            sigma_log_scale: 0.02,
            reference_dt_s: 1.0 / 25.0,
            alignment: Alignment::Homography,
            estimator: Estimator::MonteCarlo,
            viterbi: false,
            lambda_edge: 0.02,
            lambda_fg: 0.1,
            occupancy_sigma_m: 0.3,
            valid_ground: Vec::new(),
            still_speed_m_s: 0.15,
            evidence: EvidenceOptions::default(),
            seed: 1,
        }
    }
}

fn invalid(name: &'static str, value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name, value, expected }
}

impl ParticleOptions {
    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a particle count outside 1..=[`MAX_PARTICLES`], a Viterbi
    /// estimator without `viterbi`, non-finite or negative deviations, scales that are not positive,
    /// a valid-ground polygon of 1-2 points or non-finite corners, and the evidence options' errors.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_PARTICLES).contains(&self.particles) {
            return Err(invalid("particles", self.particles.to_string(), "1 to 20,000 particles"));
        }
        let deviations = [
            self.sigma_theta,
            self.sigma_mu,
            self.sigma_mu_rate,
            self.sigma_xy_m,
            self.sigma_v_m,
            self.sigma_log_scale,
        ];
        if !deviations.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(invalid("noise", format!("{deviations:?}"), "finite deviations of 0 or more"));
        }
        let scales =
            [self.reference_dt_s, self.lambda_edge, self.lambda_fg, self.occupancy_sigma_m, self.still_speed_m_s];
        if !scales.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(invalid("scales", format!("{scales:?}"), "positive, finite time step, λs, σ_o and speed"));
        }
        if matches!(self.estimator, Estimator::Viterbi | Estimator::ViterbiWeighted) && !self.viterbi {
            return Err(invalid("estimator", self.estimator.name().into(), "viterbi: true for a Viterbi estimator"));
        }
        let g = &self.valid_ground;
        if (1..3).contains(&g.len()) || !g.iter().flatten().all(|v| v.is_finite()) {
            return Err(invalid("valid_ground", format!("{g:?}"), "no polygon, or 3+ finite corners"));
        }
        self.evidence.validate()
    }
}

/// One particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    /// Ground X, metres.
    pub x: f32,
    /// Ground Y, metres.
    pub y: f32,
    /// Viewpoint θ, radians in [-π, π).
    pub theta: f32,
    /// Gait phase µ in [0, 1).
    pub mu: f32,
    /// µ̇, cycles per reference frame.
    pub mu_rate: f32,
    /// In the image plane (no calibration): the person's scale, pixels per metre, with (x, y)
    /// the feet in pixels. 0 in a calibrated scene.
    pub ppm: f32,
}

/// A state estimate and what the model says for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The state.
    pub state: Particle,
    /// The 13 joints in the frame, pixels.
    pub joints_2d: [[f32; 2]; JOINT_COUNT],
    /// The 13 joints in the world, metres.
    pub joints_3d: [[f32; 3]; JOINT_COUNT],
    /// The bounds `[x1, y1, x2, y2]` of the projected silhouette, pixels (NaN if it is behind the
    /// camera).
    pub bbox: [f32; 4],
}

/// One tracked person.
#[derive(Debug, Clone)]
pub struct Person {
    id: u32,
    particles: Vec<Particle>,
    weights: Vec<f32>,
    log_likelihood: Vec<f32>,
    /// Viterbi scores and the states they belong to (before resampling).
    delta: Vec<f32>,
    previous: Vec<Particle>,
    previous_delta: Vec<f32>,
    /// Each previous particle's motion direction and units per metre ([`ParticleTracker::motion`]).
    previous_heading: Vec<[f32; 3]>,
    resampled: Vec<Particle>,
    estimates: [Option<Estimate>; 4],
    /// The MC ground position of the last few frames, for the standing test.
    history: [[f32; 3]; 8],
    history_len: usize,
    still: bool,
    rng: Rng,
}

impl Person {
    /// The person's id.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// The particles after the last update (resampled: equal weights).
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// The estimate of `estimator` at the last update (`None` before any, or for a Viterbi
    /// estimator without `viterbi`).
    pub fn estimate(&self, estimator: Estimator) -> Option<&Estimate> {
        self.estimates[estimator as usize].as_ref()
    }

    /// Whether the person is standing still (upper-body matching).
    pub fn is_still(&self) -> bool {
        self.still
    }
}

/// Scratch for one particle's projection.
#[derive(Debug, Clone)]
struct Scratch {
    silhouette: Vec<f32>,
    points: Vec<[f32; 2]>,
}

/// The calibrated particle filter for several people.
#[derive(Debug, Clone)]
pub struct ParticleTracker {
    options: ParticleOptions,
    model: TorusModel,
    /// The scene's camera; `None` in the image plane (positions are pixels, scales per particle).
    camera: Option<SceneCamera>,
    evidence: Evidence,
    people: Vec<Person>,
    next_id: u32,
    last_s: Option<f64>,
    rng: Rng,
    scratch: Scratch,
    head_joint: usize,
    /// Every view's silhouette at [`PHASE_SAMPLES`] phases, view-major: the regressors are smooth,
    /// so linear interpolation between samples replaces evaluating them per particle.
    table: Vec<f32>,
}

/// Phases per view in the silhouette table (a step of 0.4 % of a cycle).
pub const PHASE_SAMPLES: usize = 256;

/// A Gaussian draw with deviation `sd`.
fn gauss(rng: &mut Rng, sd: f32) -> f32 {
    if sd == 0.0 {
        0.0
    } else {
        rng.normal() * sd
    }
}

fn wrap_unit(mu: f32) -> f32 {
    let m = mu.rem_euclid(1.0);
    if m >= 1.0 {
        0.0
    } else {
        m
    }
}

/// Whether (x, y) is inside the polygon (even-odd rule).
fn inside(poly: &[[f32; 2]], x: f32, y: f32) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        if (a[1] > y) != (b[1] > y) && x < (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1]) + a[0] {
            c = !c;
        }
    }
    c
}

impl ParticleTracker {
    /// A tracker of `model` in the scene of `camera`.
    ///
    /// # Errors
    /// As [`ParticleOptions::validate`].
    pub fn new(model: TorusModel, camera: SceneCamera, options: ParticleOptions) -> Result<Self> {
        Self::with_scene(model, Some(camera), options)
    }

    /// A tracker in the image plane, for an uncalibrated camera (a webcam): each particle's (x, y)
    /// is the feet's pixel and its scale the person's pixels per metre; landmarks are placed by
    /// the similarity of eq. 4.24 (upright, no perspective), and a person moves in the image along
    /// the facing direction's image side (−sin θ) by the same σ_V, in metres at their scale.
    ///
    /// # Errors
    /// As [`ParticleOptions::validate`]; `valid_ground` is a polygon in pixels here.
    pub fn image_plane(model: TorusModel, options: ParticleOptions) -> Result<Self> {
        Self::with_scene(model, None, options)
    }

    fn with_scene(model: TorusModel, camera: Option<SceneCamera>, options: ParticleOptions) -> Result<Self> {
        options.validate()?;
        let evidence = Evidence::new(options.evidence)?;
        let scratch = Scratch {
            silhouette: vec![0.0; model.silhouette_len()],
            points: vec![[0.0; 2]; model.landmarks() + JOINT_COUNT],
        };
        let rng = Rng::new(options.seed);
        let len = model.silhouette_len();
        let mut table = vec![0.0; model.views().len() * PHASE_SAMPLES * len];
        for (v, chunk) in table.chunks_exact_mut(PHASE_SAMPLES * len).enumerate() {
            for (k, out) in chunk.chunks_exact_mut(len).enumerate() {
                model.silhouette_into(v, k as f32 / PHASE_SAMPLES as f32, out)?;
            }
        }
        Ok(Self {
            options,
            model,
            camera,
            evidence,
            people: Vec::new(),
            next_id: 1,
            last_s: None,
            rng,
            scratch,
            head_joint: crate::skeleton::Joint::Head.index(),
            table,
        })
    }

    /// The options.
    pub fn options(&self) -> &ParticleOptions {
        &self.options
    }

    /// The people tracked.
    pub fn people(&self) -> &[Person] {
        &self.people
    }

    /// The evidence of the last frame.
    pub fn evidence(&self) -> &Evidence {
        &self.evidence
    }

    /// Forgets every person and the background.
    pub fn reset(&mut self) {
        self.people.clear();
        self.evidence.reset();
        self.last_s = None;
    }

    /// Stops tracking person `id` (no effect for an unknown id).
    pub fn remove(&mut self, id: u32) {
        self.people.retain(|p| p.id != id);
    }

    /// Starts tracking a person standing at ground point `ground` (metres): particles within
    /// `spread_m` of it, θ around `theta` (within ± `theta_spread`, or anywhere for π), µ anywhere,
    /// µ̇ near a walking cadence of 0.9 cycles/s. Returns the new id.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for an image-plane tracker, non-finite values or a negative spread;
    /// [`Error::LimitExceeded`] past [`MAX_PEOPLE`].
    pub fn add_person(&mut self, ground: [f32; 2], theta: f32, theta_spread: f32, spread_m: f32) -> Result<u32> {
        let vals = [ground[0], ground[1], theta, theta_spread, spread_m];
        if self.camera.is_none() || !vals.iter().all(|v| v.is_finite()) || theta_spread < 0.0 || spread_m < 0.0 {
            return Err(invalid(
                "person",
                format!("{vals:?}"),
                "a calibrated tracker (add_person_in_image otherwise), a finite ground point and angle, spreads of 0 \
                 or more",
            ));
        }
        self.start(ground, spread_m, theta, theta_spread, None)
    }

    /// Starts a person in the image plane ([`Self::image_plane`]): feet at pixel `feet`, `ppm`
    /// pixels per metre (a 1.7 m person `1.7 ppm` pixels tall), θ as in [`Self::add_person`],
    /// positions within `spread_px`, scales within 5 %.
    ///
    /// # Errors
    /// As [`Self::add_person`], and [`Error::InvalidOption`] for a scale that is not positive or a
    /// tracker with a calibration.
    pub fn add_person_in_image(
        &mut self,
        feet: [f32; 2],
        ppm: f32,
        theta: f32,
        theta_spread: f32,
        spread_px: f32,
    ) -> Result<u32> {
        let vals = [feet[0], feet[1], ppm, theta, theta_spread, spread_px];
        if self.camera.is_some()
            || !vals.iter().all(|v| v.is_finite())
            || ppm <= 0.0
            || theta_spread < 0.0
            || spread_px < 0.0
        {
            return Err(invalid(
                "person",
                format!("{vals:?}"),
                "an image-plane tracker, finite values, a positive scale and spreads of 0 or more",
            ));
        }
        self.start(feet, spread_px, theta, theta_spread, Some(ppm))
    }

    /// Draws a new person's particles around `centre` (metres, or pixels with a scale `ppm`).
    fn start(&mut self, centre: [f32; 2], spread: f32, theta: f32, theta_spread: f32, ppm: Option<f32>) -> Result<u32> {
        if self.people.len() >= MAX_PEOPLE {
            return Err(Error::LimitExceeded {
                what: "people tracked",
                value: self.people.len() as u64 + 1,
                limit: MAX_PEOPLE as u64,
            });
        }
        let n = self.options.particles;
        let mut rng = self.rng.fork(u64::from(self.next_id));
        let cadence = 0.9 * self.options.reference_dt_s;
        let particles = (0..n)
            .map(|_| Particle {
                x: centre[0] + gauss(&mut rng, spread),
                y: centre[1] + gauss(&mut rng, spread),
                theta: wrap_angle(theta + rng.range(-theta_spread, theta_spread)),
                mu: rng.next_f32(),
                mu_rate: cadence * (1.0 + 0.15 * rng.normal()),
                ppm: ppm.map_or(0.0, |s| s * (1.0 + 0.05 * rng.normal()).max(0.5)),
            })
            .collect::<Vec<_>>();
        self.push_person(particles, rng)
    }

    fn push_person(&mut self, particles: Vec<Particle>, rng: Rng) -> Result<u32> {
        let n = particles.len();
        let id = self.next_id;
        self.next_id += 1;
        self.people.push(Person {
            id,
            previous: particles.clone(),
            previous_heading: vec![[1.0, 0.0, 1.0]; n],
            resampled: particles.clone(),
            particles,
            weights: vec![1.0 / n as f32; n],
            log_likelihood: vec![0.0; n],
            delta: vec![0.0; n],
            previous_delta: vec![0.0; n],
            estimates: [None; 4],
            history: [[0.0; 3]; 8],
            history_len: 0,
            still: false,
            rng,
        });
        Ok(id)
    }

    /// Where particle `p` moves when it walks: the unit ground direction it faces in a calibrated
    /// scene, (−sin θ, ½ cos θ) in the image plane (the image side it faces, and down the image,
    /// foreshortened, when it faces the camera), and the units of its position per metre (1, or
    /// its pixels per metre).
    fn motion(&self, p: &Particle) -> ([f32; 2], f32) {
        match &self.camera {
            Some(camera) => {
                let c = camera.centre();
                let (s, co) = ((c[1] - p.y).atan2(c[0] - p.x) - p.theta).sin_cos();
                ([co, s], 1.0)
            }
            // Facing the camera (θ = 0) is walking towards it: down the image for a camera above
            // the people, foreshortened (by half here, about a 30° tilt).
            None => ([-p.theta.sin(), 0.5 * p.theta.cos()], p.ppm),
        }
    }

    /// The silhouette of view `view` at phase µ, interpolated in the table.
    fn silhouette(&self, view: usize, mu: f32, out: &mut [f32]) {
        let len = out.len();
        let t = wrap_unit(mu) * PHASE_SAMPLES as f32;
        let k = (t as usize).min(PHASE_SAMPLES - 1);
        let f = t - k as f32;
        let base = view * PHASE_SAMPLES * len;
        let a = &self.table[base + k * len..base + (k + 1) * len];
        let k1 = (k + 1) % PHASE_SAMPLES;
        let b = &self.table[base + k1 * len..base + (k1 + 1) * len];
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            *o = x + f * (y - x);
        }
    }

    /// Projects the silhouette of `p` (landmarks then joints) into `points`; returns the feet's
    /// pixel and the person's image height in pixels, or `None` if the feet are behind the camera.
    fn project(&self, p: &Particle, silhouette: &mut [f32], points: &mut [[f32; 2]]) -> Option<([f32; 2], f32)> {
        let view = self.model.nearest_view(p.theta);
        self.silhouette(view, p.mu, silhouette);
        let head_h = silhouette[2 * (self.model.landmarks() + self.head_joint) + 1].max(0.5);
        let Some(camera) = &self.camera else {
            // The image plane: upright, `ppm` pixels per metre, feet at (x, y).
            for (pt, uh) in points.iter_mut().zip(silhouette.chunks_exact(2)) {
                *pt = [p.x + uh[0] * p.ppm, p.y - uh[1] * p.ppm];
            }
            return Some(([p.x, p.y], head_h * p.ppm));
        };
        let c = camera.centre();
        let to_camera = (c[1] - p.y).atan2(c[0] - p.x);
        let heading = to_camera - p.theta;
        let theta_v = self.model.views()[view].theta_rad;
        let (gs, gc) = (heading + theta_v).sin_cos();
        let g = [-gs, gc];
        let o = camera.apply([p.x, p.y, 0.0, 1.0]);
        if o[2] <= 1e-9 {
            return None;
        }
        let feet = [o[0] / o[2], o[1] / o[2]];
        let top = camera.project(p.x, p.y, head_h)?;
        let height_px = (top[0] - feet[0]).hypot(top[1] - feet[1]);
        match self.options.alignment {
            Alignment::Homography => {
                let a = camera.apply([g[0], g[1], 0.0, 0.0]);
                let b = camera.apply([0.0, 0.0, 1.0, 0.0]);
                for (pt, uh) in points.iter_mut().zip(silhouette.chunks_exact(2)) {
                    let (u, h) = (uh[0], uh[1]);
                    let w = u * a[2] + h * b[2] + o[2];
                    *pt = if w > 1e-9 {
                        [(u * a[0] + h * b[0] + o[0]) / w, (u * a[1] + h * b[1] + o[1]) / w]
                    } else {
                        [f32::NAN; 2]
                    };
                }
            }
            Alignment::Similarity => {
                let up = [(top[0] - feet[0]) / head_h, (top[1] - feet[1]) / head_h];
                let right = [-up[1], up[0]];
                for (pt, uh) in points.iter_mut().zip(silhouette.chunks_exact(2)) {
                    let (u, h) = (uh[0], uh[1]);
                    *pt = [feet[0] + u * right[0] + h * up[0], feet[1] + u * right[1] + h * up[1]];
                }
            }
        }
        Some((feet, height_px))
    }

    /// log p(I | χ) of one particle, `-inf` where it is invalid.
    fn log_likelihood(&self, p: &Particle, upper_only: bool, scratch: &mut Scratch) -> f32 {
        let o = &self.options;
        if !o.valid_ground.is_empty() && !inside(&o.valid_ground, p.x, p.y) {
            return f32::NEG_INFINITY;
        }
        let Some((feet, height)) = self.project(p, &mut scratch.silhouette, &mut scratch.points) else {
            return f32::NEG_INFINITY;
        };
        let (w, h) = (self.evidence.width() as f32, self.evidence.height() as f32);
        let feet_in = feet[0] >= 0.0 && feet[1] >= 0.0 && feet[0] < w && feet[1] < h;
        if !feet_in || height.is_nan() || height <= 4.0 {
            return f32::NEG_INFINITY;
        }
        let n = self.model.landmarks();
        let cap = 0.1 * height;
        let step = (0.04 * height).max(1.0);
        let (mut edge, mut agree, mut count) = (0.0f32, 0.0f32, 0usize);
        for l in 0..n {
            if upper_only && !self.model.is_upper(l) {
                continue;
            }
            let x = scratch.points[l];
            let (prev, next) = (scratch.points[(l + n - 1) % n], scratch.points[(l + 1) % n]);
            let t = [next[0] - prev[0], next[1] - prev[1]];
            let len = t[0].hypot(t[1]);
            count += 1;
            let d = self.evidence.edge_distance(x[0], x[1]).unwrap_or(cap);
            edge += d.min(cap);
            if len > 1e-6 && len.is_finite() {
                // Outward normal of an anticlockwise (on screen) contour.
                let nrm = [-t[1] / len, t[0] / len];
                let inner = self.evidence.is_foreground(x[0] - step * nrm[0], x[1] - step * nrm[1]);
                let outer = self.evidence.is_foreground(x[0] + step * nrm[0], x[1] + step * nrm[1]);
                agree += 0.5 * (f32::from(u8::from(inner)) + f32::from(u8::from(!outer)));
            }
        }
        if count == 0 {
            return f32::NEG_INFINITY;
        }
        let d_edge = edge / (count as f32 * height);
        let d_fg = 1.0 - agree / count as f32;
        -d_edge / o.lambda_edge - d_fg / o.lambda_fg
    }

    /// log p(χ | χ') of the dynamics, up to a constant (for the Viterbi path), for a `from` whose
    /// heading has (cos, sin) `dir`, with the deviations of `noise` (θ, µ, µ̇, along, across) for
    /// this step.
    fn log_transition(from: &Particle, motion: [f32; 3], to: &Particle, steps: f32, noise: &[f32; 6]) -> f32 {
        let (dir, m) = ([motion[0], motion[1]], motion[2]);
        let dth = wrap_angle(to.theta - from.theta);
        let dmu = {
            let d = to.mu - from.mu - steps * from.mu_rate;
            d - d.round()
        };
        let drate = to.mu_rate - from.mu_rate;
        // Position: σ_XY² I + σ_V² V Vᵀ along the facing direction of `from`.
        // In metres (image plane: pixels over the scale).
        let (dx, dy) = ((to.x - from.x) / m, (to.y - from.y) / m);
        let len = dir[0].hypot(dir[1]);
        let (along, across) = if len > 1e-6 {
            let d = [dir[0] / len, dir[1] / len];
            (dx * d[0] + dy * d[1], -dx * d[1] + dy * d[0])
        } else {
            (0.0, dx.hypot(dy))
        };
        let scale = if from.ppm > 0.0 && to.ppm > 0.0 { (to.ppm / from.ppm).ln() } else { 0.0 };
        -0.5 * ((dth * noise[0]).powi(2)
            + (dmu * noise[1]).powi(2)
            + (drate * noise[2]).powi(2)
            + (along * noise[3]).powi(2)
            + (across * noise[4]).powi(2)
            + (scale * noise[5]).powi(2))
    }

    /// 1/σ of each term of [`Self::log_transition`] for a step of `steps` (0 for a noise of 0:
    /// that term is left out).
    fn inverse_noise(&self, steps: f32) -> [f32; 6] {
        let o = &self.options;
        let k = steps.sqrt();
        let inv = |s: f32| if s > 0.0 { 1.0 / (s * k) } else { 0.0 };
        [
            inv(o.sigma_theta),
            inv(o.sigma_mu),
            inv(o.sigma_mu_rate),
            inv((o.sigma_xy_m.powi(2) + o.sigma_v_m.powi(2)).sqrt()),
            inv(o.sigma_xy_m.max(1e-4)),
            inv(o.sigma_log_scale),
        ]
    }

    /// The model's 2D and 3D joints for state `p`.
    fn pose_of(&self, p: &Particle, scratch: &mut Scratch) -> Estimate {
        let mut joints_2d = [[f32::NAN; 2]; JOINT_COUNT];
        let mut bbox = [f32::NAN; 4];
        if self.project(p, &mut scratch.silhouette, &mut scratch.points).is_some() {
            let n = self.model.landmarks();
            joints_2d.copy_from_slice(&scratch.points[n..n + JOINT_COUNT]);
            bbox = scratch.points[..n]
                .iter()
                .fold([f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY], |b, q| {
                    [b[0].min(q[0]), b[1].min(q[1]), b[2].max(q[0]), b[3].max(q[1])]
                });
        }
        let mut oriented = [[0.0; 3]; JOINT_COUNT];
        self.model.pose_into(p.mu, p.theta, &mut oriented);
        // World = R_z(∠c − π/2) K + (X, Y, 0) (see the torus model's frame); in the image plane,
        // K itself (the frame of a camera at azimuth 0, feet at the origin).
        let joints_3d = match &self.camera {
            Some(camera) => {
                let c = camera.centre();
                let (s, co) = ((c[1] - p.y).atan2(c[0] - p.x) - PI / 2.0).sin_cos();
                oriented.map(|[x, y, z]| [co * x - s * y + p.x, s * x + co * y + p.y, z])
            }
            None => oriented,
        };
        Estimate { state: *p, joints_2d, joints_3d, bbox }
    }

    /// The model's 2D and 3D joints for any state (for measuring particles against the truth).
    pub fn pose(&mut self, p: &Particle) -> Estimate {
        let mut scratch = std::mem::replace(&mut self.scratch, Scratch { silhouette: Vec::new(), points: Vec::new() });
        let e = self.pose_of(p, &mut scratch);
        self.scratch = scratch;
        e
    }

    /// Reads frame `frame` taken at `timestamp_s` seconds: updates the evidence and every person's
    /// particles (predict, weigh, estimate, resample).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a timestamp that is not finite or not after the last one; the
    /// tracker is unchanged then.
    pub fn update(&mut self, frame: &GrayImage, timestamp_s: f64) -> Result<()> {
        if !timestamp_s.is_finite() || self.last_s.is_some_and(|t| timestamp_s <= t) {
            return Err(invalid("timestamp", timestamp_s.to_string(), "finite seconds, after the last frame's"));
        }
        let dt = self.last_s.map_or(self.options.reference_dt_s, |t| (timestamp_s - t) as f32);
        self.last_s = Some(timestamp_s);
        let steps = (dt / self.options.reference_dt_s).clamp(1e-3, 250.0);
        self.evidence.update(frame);
        // Every other person's last MC position, for the occupancy re-weighting.
        let mut others = [[f32::NAN; 3]; MAX_PEOPLE];
        for (slot, p) in others.iter_mut().zip(&self.people) {
            if let Some(e) = p.estimate(Estimator::MonteCarlo) {
                *slot = [e.state.x, e.state.y, p.id as f32];
            }
        }
        // (In the image plane the distances below are pixels over each particle's scale.)
        let mut people = std::mem::take(&mut self.people);
        let mut scratch = std::mem::replace(&mut self.scratch, Scratch { silhouette: Vec::new(), points: Vec::new() });
        for person in &mut people {
            self.step(person, steps, &others[..], &mut scratch);
        }
        self.people = people;
        self.scratch = scratch;
        Ok(())
    }

    fn step(&self, person: &mut Person, steps: f32, others: &[[f32; 3]], scratch: &mut Scratch) {
        let o = &self.options;
        let k = steps.sqrt();
        let n = person.particles.len();
        // Predict: the resampled set moves by the dynamics.
        for i in 0..n {
            let (dir, m) = self.motion(&person.particles[i]);
            let rng = &mut person.rng;
            let p = &mut person.particles[i];
            let nv = gauss(rng, o.sigma_v_m * k);
            p.x += m * (nv * dir[0] + gauss(rng, o.sigma_xy_m * k));
            p.y += m * (nv * dir[1] + gauss(rng, o.sigma_xy_m * k));
            if p.ppm > 0.0 {
                p.ppm *= gauss(rng, o.sigma_log_scale * k).exp();
            }
            p.theta = wrap_angle(p.theta + gauss(rng, o.sigma_theta * k));
            p.mu = wrap_unit(p.mu + steps * p.mu_rate + gauss(rng, o.sigma_mu * k));
            p.mu_rate += gauss(rng, o.sigma_mu_rate * k);
        }
        // Weigh.
        let still = person.still;
        let mut best = f32::NEG_INFINITY;
        for i in 0..n {
            let p = person.particles[i];
            let mut ll = self.log_likelihood(&p, still, scratch);
            for other in others {
                if other[2].is_finite() && other[2] as u32 != person.id {
                    let m = if p.ppm > 0.0 { p.ppm } else { 1.0 };
                    let d2 = ((p.x - other[0]).powi(2) + (p.y - other[1]).powi(2)) / (m * m);
                    ll += (1.0 - 0.9 * (-d2 / (2.0 * o.occupancy_sigma_m.powi(2))).exp()).ln();
                }
            }
            person.log_likelihood[i] = ll;
            best = best.max(ll);
        }
        let mut total = 0.0f32;
        for (w, &ll) in person.weights.iter_mut().zip(&person.log_likelihood) {
            *w = if best.is_finite() { (ll - best).exp() } else { 1.0 };
            total += *w;
        }
        for w in &mut person.weights {
            *w /= total;
        }
        // Viterbi: δ_n = ll_n + max_m (δ'_m + log p(χ_n | χ'_m)).
        if o.viterbi {
            let first = person.estimates[0].is_none();
            let noise = self.inverse_noise(steps);
            for i in 0..n {
                let to = person.particles[i];
                let ll = person.log_likelihood[i];
                let mut m = if first { 0.0 } else { f32::NEG_INFINITY };
                if !first {
                    for ((from, &d), &motion) in
                        person.previous.iter().zip(&person.previous_delta).zip(&person.previous_heading)
                    {
                        if d.is_finite() {
                            m = m.max(d + Self::log_transition(from, motion, &to, steps, &noise));
                        }
                    }
                }
                person.delta[i] = ll + m;
            }
            // Keep scores bounded: subtract the best.
            let top = person.delta.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            if top.is_finite() {
                for d in &mut person.delta {
                    *d -= top;
                }
            }
        }
        self.estimate(person, scratch);
        // Standing still: the MC position's speed over the last frames.
        if let Some(e) = person.estimates[0] {
            let h = &mut person.history;
            h.rotate_right(1);
            let m = if e.state.ppm > 0.0 { e.state.ppm } else { 1.0 };
            h[0] = [e.state.x / m, e.state.y / m, steps * o.reference_dt_s];
            person.history_len = (person.history_len + 1).min(h.len());
            if person.history_len == h.len() {
                let span: f32 = h[..h.len() - 1].iter().map(|v| v[2]).sum();
                let last = h[h.len() - 1];
                let speed = (h[0][0] - last[0]).hypot(h[0][1] - last[1]) / span.max(1e-6);
                if !person.still && speed < o.still_speed_m_s {
                    person.still = true;
                } else if person.still && speed > 2.0 * o.still_speed_m_s {
                    // Moving again: re-draw the pose over the whole torus.
                    person.still = false;
                    for p in person.particles.iter_mut() {
                        p.theta = person.rng.range(-PI, PI);
                        p.mu = person.rng.next_f32();
                    }
                }
            }
        }
        // Keep this set for the next Viterbi step, then resample (systematic).
        if o.viterbi {
            person.previous.copy_from_slice(&person.particles);
            person.previous_delta.copy_from_slice(&person.delta);
            for (d, p) in person.previous_heading.iter_mut().zip(&person.particles) {
                let (dir, m) = self.motion(p);
                *d = [dir[0], dir[1], m];
            }
        }
        let u0 = person.rng.next_f32() / n as f32;
        let mut cum = person.weights[0];
        let mut j = 0;
        for i in 0..n {
            let u = u0 + i as f32 / n as f32;
            while u > cum && j + 1 < n {
                j += 1;
                cum += person.weights[j];
            }
            person.resampled[i] = person.particles[j];
        }
        std::mem::swap(&mut person.particles, &mut person.resampled);
    }

    fn estimate(&self, person: &mut Person, scratch: &mut Scratch) {
        let ps = &person.particles;
        let ws = &person.weights;
        let mean_of = |sel: &dyn Fn(usize) -> f32| {
            let (mut x, mut y, mut ts, mut tc, mut ms, mut mc, mut r, mut total) =
                (0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            let mut ppm = 0.0f32;
            for (i, p) in ps.iter().enumerate() {
                let w = ws[i] * sel(i);
                x += w * p.x;
                y += w * p.y;
                ts += w * p.theta.sin();
                tc += w * p.theta.cos();
                ms += w * (TAU * p.mu).sin();
                mc += w * (TAU * p.mu).cos();
                r += w * p.mu_rate;
                ppm += w * p.ppm;
                total += w;
            }
            (total > 0.0).then(|| Particle {
                x: x / total,
                y: y / total,
                theta: wrap_angle(ts.atan2(tc)),
                mu: wrap_unit(ms.atan2(mc) / TAU),
                mu_rate: r / total,
                ppm: ppm / total,
            })
        };
        let mc = mean_of(&|_| 1.0);
        let map = ws.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| ps[i]);
        let (viterbi, weighted) = if self.options.viterbi {
            let v = person.delta.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| ps[i]);
            let around = v.and_then(|v| {
                mean_of(&|i| {
                    let p = &ps[i];
                    let m = if v.ppm > 0.0 { v.ppm } else { 1.0 };
                    let near = (p.x - v.x).hypot(p.y - v.y) < 0.3 * m && wrap_angle(p.theta - v.theta).abs() < PI / 8.0;
                    f32::from(u8::from(near))
                })
            });
            (v, around.or(v))
        } else {
            (None, None)
        };
        let states = [mc, map, viterbi, weighted];
        for (slot, s) in person.estimates.iter_mut().zip(states) {
            *slot = s.map(|s| self.pose_of(&s, scratch));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    #[test]
    fn polygons_contain_their_inside() {
        let sq = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert!(inside(&sq, 1.0, 1.0));
        assert!(!inside(&sq, 3.0, 1.0) && !inside(&sq, -0.1, 1.0));
    }

    #[test]
    fn bad_options_are_errors() {
        let bad = [
            ParticleOptions { particles: 0, ..ParticleOptions::default() },
            ParticleOptions { sigma_theta: f32::NAN, ..ParticleOptions::default() },
            ParticleOptions { lambda_edge: 0.0, ..ParticleOptions::default() },
            ParticleOptions { estimator: Estimator::Viterbi, ..ParticleOptions::default() },
            ParticleOptions { valid_ground: vec![[0.0, 0.0]], ..ParticleOptions::default() },
        ];
        for o in bad {
            assert!(o.validate().is_err(), "{o:?}");
        }
        assert!(ParticleOptions::default().validate().is_ok());
    }
}
