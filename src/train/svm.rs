//! Linear SVM training for the cascade rejectors (thesis sect. 6.3.2): each rejector is a linear SVM
//! on one HOG block's descriptor (36 to 324 values), trained on a few thousand examples, 2,500 of them
//! per tree branch, so the solver has to be fast.
//!
//! The solver is the dual coordinate descent of Hsieh, Chang, Lin, Keerthi & Sundararajan 2008, "A
//! dual coordinate descent method for large-scale linear SVM" (ICML), as in LIBLINEAR's
//! `solve_l2r_l1l2_svc` (`-s 3` for the hinge loss, `-s 1` for the squared hinge), with:
//!
//! - a bias as an augmented feature of value 1 (LIBLINEAR's `-B 1`): the bias is regularised with
//!   the weights, so the problem solved is
//!   `min ½(|w|² + b²) + Σᵢ Cᵢ ξ(yᵢ(w·xᵢ + b))` with `ξ(m) = max(0, 1 - m)` or its square;
//! - per-class costs `Cᵢ = c · positive_weight` or `c · negative_weight` (LIBLINEAR's `-w1`, `-w-1`);
//! - a random permutation of the examples every outer iteration, drawn from the caller's [`Rng`];
//! - shrinking (LIBLINEAR's heuristic: an example whose variable sits at a bound with a gradient
//!   pushing past the previous pass's extreme projected gradients leaves the active set; all come
//!   back for a final check before convergence is declared);
//! - the stopping rule `max PG - min PG < epsilon` on the projected gradient, or `max_iterations`
//!   outer passes.
//!
//! [`roc_threshold`] picks a rejector's threshold on out-of-bag scores the way the thesis does: the
//! ROC point closest to (FP = 0, TP = 1).

use crate::error::{Error, Result};
use crate::train::rng::Rng;

/// LIBLINEAR's default stopping tolerance on `max PG - min PG` for the dual solvers.
pub const DEFAULT_EPSILON: f32 = 0.1;
/// LIBLINEAR's default cap on outer iterations of the dual coordinate descent.
pub const DEFAULT_MAX_ITERATIONS: usize = 1000;
/// Projected gradients smaller than this do not trigger an update (LIBLINEAR's 1e-12).
const PG_ZERO: f64 = 1e-12;

/// The loss on the margin `m = y (w·x + b)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loss {
    /// `max(0, 1 - m)`: the L1-loss SVM (LIBLINEAR `-s 3`); its dual variables are boxed in `[0, C]`.
    Hinge,
    /// `max(0, 1 - m)²`: the L2-loss SVM (LIBLINEAR `-s 1`, its default); smooth, usually converges
    /// in fewer passes.
    SquaredHinge,
}

/// Training options. [`Default`]: `c = 1`, both class weights 1, [`Loss::SquaredHinge`],
/// `epsilon = 0.1`, `max_iterations = 1000` (LIBLINEAR's defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct SvmOptions {
    /// The cost `C` of a unit of loss against the regulariser `½|w|²`. Finite, > 0.
    pub c: f32,
    /// Multiplies `c` for positive examples (e.g. raise it when positives are few). Finite, > 0.
    pub positive_weight: f32,
    /// Multiplies `c` for negative examples. Finite, > 0.
    pub negative_weight: f32,
    /// The loss.
    pub loss: Loss,
    /// Stop when the spread of projected gradients `max PG - min PG` falls below this. Finite, > 0.
    pub epsilon: f32,
    /// Stop after this many passes over the (active) examples even if not converged. > 0.
    pub max_iterations: usize,
}

impl Default for SvmOptions {
    fn default() -> Self {
        Self {
            c: 1.0,
            positive_weight: 1.0,
            negative_weight: 1.0,
            loss: Loss::SquaredHinge,
            epsilon: DEFAULT_EPSILON,
            max_iterations: DEFAULT_MAX_ITERATIONS,
        }
    }
}

/// A trained linear classifier: positive iff `w·x + b` is above the chosen threshold (0 for the SVM
/// itself).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSvm {
    /// `w`, one weight per feature.
    pub weights: Vec<f32>,
    /// `b`.
    pub bias: f32,
}

impl LinearSvm {
    /// The decision value `w·x + b`. `x` should have `weights.len()` values; extra values are
    /// ignored and missing ones count as 0 (checked in debug builds only: this is the hot path).
    pub fn decision(&self, x: &[f32]) -> f32 {
        debug_assert_eq!(x.len(), self.weights.len());
        dot(&self.weights, x) + self.bias
    }
}

/// How training went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainReport {
    /// Outer passes made (each over the active examples in a fresh random order).
    pub iterations: usize,
    /// Whether the projected-gradient criterion was met (false: stopped at `max_iterations`).
    pub converged: bool,
}

/// Trains a linear SVM on `labels.len()` examples of `dims` features each, stored row after row in
/// `features` (example `i` is `features[i * dims..(i + 1) * dims]`); `labels[i]` is true for a
/// positive. `rng` draws the visiting order of each pass, so a seed reproduces the model exactly.
///
/// # Errors
/// [`Error::InvalidOption`] if `dims` is 0, `features.len()` is not `labels.len() * dims`, a class
/// has no example, a feature is not finite, or an option is out of range (see [`SvmOptions`]).
///
/// # Allocations
/// The dual variables, their diagonal terms and an index (O(n)), the weights (O(dims)).
pub fn train(
    features: &[f32],
    dims: usize,
    labels: &[bool],
    options: &SvmOptions,
    rng: &mut Rng,
) -> Result<(LinearSvm, TrainReport)> {
    validate(features, dims, labels, options)?;
    let (svm, _, report) = solve(features, dims, labels, options, rng);
    Ok((svm, report))
}

fn invalid(name: &'static str, value: impl ToString, expected: &'static str) -> Error {
    Error::InvalidOption { name, value: value.to_string(), expected }
}

fn validate(features: &[f32], dims: usize, labels: &[bool], options: &SvmOptions) -> Result<()> {
    if dims == 0 {
        return Err(invalid("dims", dims, "at least one feature per example"));
    }
    if labels.len().checked_mul(dims) != Some(features.len()) {
        return Err(invalid("features.len()", features.len(), "labels.len() * dims values"));
    }
    let positives = labels.iter().filter(|&&l| l).count();
    if positives == 0 || positives == labels.len() {
        return Err(invalid(
            "labels",
            format!("{positives} positive of {}", labels.len()),
            "at least one example of each class",
        ));
    }
    // A branch-free pass first (it vectorises; every rejector candidate goes through it), the
    // position only for the error.
    let all_finite = features.chunks(64).all(|c| c.iter().fold(true, |ok, x| ok & x.is_finite()));
    if let Some(i) = (!all_finite).then(|| features.iter().position(|x| !x.is_finite())).flatten() {
        return Err(invalid("features", format!("{} at index {i}", features[i]), "finite values"));
    }
    let positive_finite = |name: &'static str, v: f32| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(invalid(name, v, "a finite value > 0"))
        }
    };
    positive_finite("c", options.c)?;
    positive_finite("positive_weight", options.positive_weight)?;
    positive_finite("negative_weight", options.negative_weight)?;
    positive_finite("epsilon", options.epsilon)?;
    // The per-class cost itself must not overflow.
    positive_finite("c * positive_weight", options.c * options.positive_weight)?;
    positive_finite("c * negative_weight", options.c * options.negative_weight)?;
    if options.max_iterations == 0 {
        return Err(invalid("max_iterations", 0, "at least 1"));
    }
    Ok(())
}

/// What [`solve`] returns: the model, the dual variables (for tests) and the report.
type Solution = (LinearSvm, Vec<f64>, TrainReport);

/// The solver proper, on validated input: [`solve_body`] compiled for AVX2 where the CPU has it.
///
/// Why: rejector selection trains one SVM per candidate block (2,500 a branch), and the dot
/// products and weight updates are most of the solver's time; the baseline x86-64 build has only
/// SSE2. The explicit lanes of [`dot`] fix the order of every addition and Rust never fuses a
/// multiply and an add by itself, so both builds give the same bits (tested).
///
/// The weights are f32 (LIBLINEAR keeps them in double): eight lanes a 256-bit vector and no
/// conversion in the two inner loops. The dual variables, the bias and the gradients stay f64;
/// the tests check the optimum, the KKT conditions and the duality gap to 1e-3.
fn solve(features: &[f32], dims: usize, labels: &[bool], options: &SvmOptions, rng: &mut Rng) -> Solution {
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { solve_avx2(features, dims, labels, options, rng) };
    }
    solve_body::<true>(features, dims, labels, options, rng)
}

/// [`solve_body`] with AVX2 enabled.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "avx2")]
unsafe fn solve_avx2(features: &[f32], dims: usize, labels: &[bool], options: &SvmOptions, rng: &mut Rng) -> Solution {
    solve_body::<true>(features, dims, labels, options, rng)
}

/// The dual coordinate descent, with LIBLINEAR's shrinking if `SHRINK` (always but in a test that
/// checks shrinking changes nothing but the time); inlined into [`solve`] and [`solve_avx2`].
#[inline(always)]
fn solve_body<const SHRINK: bool>(
    features: &[f32],
    dims: usize,
    labels: &[bool],
    options: &SvmOptions,
    rng: &mut Rng,
) -> Solution {
    let n = labels.len();
    let row = |i: usize| &features[i * dims..(i + 1) * dims];
    // Per class: (diagonal term D, upper bound U) of the dual, LIBLINEAR's `diag` and `upper_bound`.
    let bounds = |positive: bool| {
        let c =
            f64::from(options.c) * f64::from(if positive { options.positive_weight } else { options.negative_weight });
        match options.loss {
            Loss::Hinge => (0.0, c),
            Loss::SquaredHinge => (0.5 / c, f64::INFINITY),
        }
    };
    let (bound_pos, bound_neg) = (bounds(true), bounds(false));
    let bound = |i: usize| if labels[i] { bound_pos } else { bound_neg };
    // Q_ii = |x_i|² + 1 (the bias feature) + D_ii.
    let qd: Vec<f64> = (0..n).map(|i| f64::from(dot(row(i), row(i))) + 1.0 + bound(i).0).collect();

    let mut alpha = vec![0.0f64; n];
    let mut w = vec![0.0f32; dims];
    let mut b = 0.0f64;
    let mut index: Vec<usize> = (0..n).collect();
    let mut active = n;
    let (mut pg_max_old, mut pg_min_old) = (f64::INFINITY, f64::NEG_INFINITY);
    let epsilon = f64::from(options.epsilon);
    let mut iterations = 0;
    let mut converged = false;

    while iterations < options.max_iterations {
        iterations += 1;
        for j in 0..active {
            let k = j + rng.below((active - j) as u32) as usize;
            index.swap(j, k);
        }
        let (mut pg_max, mut pg_min) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut s = 0;
        while s < active {
            let i = index[s];
            let x = row(i);
            let y = if labels[i] { 1.0f64 } else { -1.0 };
            let (diag, upper) = bound(i);
            let g = y * (f64::from(dot(&w, x)) + b) - 1.0 + diag * alpha[i];
            let pg = if alpha[i] == 0.0 {
                if SHRINK && g > pg_max_old {
                    active -= 1;
                    index.swap(s, active);
                    continue;
                }
                g.min(0.0)
            } else if alpha[i] == upper {
                if SHRINK && g < pg_min_old {
                    active -= 1;
                    index.swap(s, active);
                    continue;
                }
                g.max(0.0)
            } else {
                g
            };
            pg_max = pg_max.max(pg);
            pg_min = pg_min.min(pg);
            if pg.abs() > PG_ZERO {
                let old = alpha[i];
                alpha[i] = (old - g / qd[i]).clamp(0.0, upper);
                let step = (alpha[i] - old) * y;
                let step32 = step as f32;
                for (wj, &xj) in w.iter_mut().zip(x) {
                    *wj += step32 * xj;
                }
                b += step;
            }
            s += 1;
        }
        if pg_max - pg_min <= epsilon {
            if active == n {
                converged = true;
                break;
            }
            // Converged on the shrunk problem: bring every example back and check them all.
            active = n;
            pg_max_old = f64::INFINITY;
            pg_min_old = f64::NEG_INFINITY;
            continue;
        }
        pg_max_old = if pg_max <= 0.0 { f64::INFINITY } else { pg_max };
        pg_min_old = if pg_min >= 0.0 { f64::NEG_INFINITY } else { pg_min };
    }

    let svm = LinearSvm { weights: w, bias: b as f32 };
    (svm, alpha, TrainReport { iterations, converged })
}

/// The ROC operating point closest to the ideal corner (false-positive rate 0, true-positive rate
/// 1), as the thesis picks a rejector's threshold on out-of-bag data. Returns
/// `(threshold, false-positive rate, true-positive rate)` for the rule "positive iff
/// `score >= threshold`"; the threshold is one of the scores, or `f32::INFINITY` when calling
/// nothing positive is best. Ties in distance go to the higher threshold.
///
/// Pairs beyond the shorter of `scores` and `labels` are ignored; a NaN score is never positive. A
/// class with no example has both its rate terms taken as 0 (its denominator as 1). Allocates a
/// sorted copy of the pairs.
pub fn roc_threshold(scores: &[f32], labels: &[bool]) -> (f32, f32, f32) {
    // Sorted by score, highest first, as integers: the score's bits mapped to an order-preserving
    // u32 (f32::total_cmp's order) above the label bit. Ties need no stable order (they turn
    // positive together), so an unstable integer sort does: it runs once per candidate block.
    let mut keys: Vec<u64> = scores
        .iter()
        .zip(labels)
        .filter(|(s, _)| !s.is_nan())
        .map(|(&s, &l)| {
            let bits = s.to_bits();
            let ordered = if bits >> 31 == 1 { !bits } else { bits | 1 << 31 };
            u64::from(ordered) << 1 | u64::from(l)
        })
        .collect();
    keys.sort_unstable_by(|a, b| b.cmp(a));
    let score = |k: u64| {
        let ordered = (k >> 1) as u32;
        f32::from_bits(if ordered >> 31 == 1 { ordered & !(1 << 31) } else { !ordered })
    };
    let positives = labels.iter().take(scores.len()).filter(|&&l| l).count().max(1) as u64;
    let negatives = labels.iter().take(scores.len()).filter(|&&l| !l).count().max(1) as u64;
    // The squared distance times (positives · negatives)², in integers: exact, so that ties are
    // ties, and no division per threshold in the sweep (it runs once per candidate block).
    let distance = |fp: u64, tp: u64| {
        let (a, b) = (u128::from(fp * positives), u128::from((positives - tp) * negatives));
        a * a + b * b
    };
    let mut best = (f32::INFINITY, 0, 0);
    let mut best_distance = distance(0, 0);
    let (mut tp, mut fp) = (0u64, 0u64);
    let mut k = 0;
    while k < keys.len() {
        let threshold = score(keys[k]);
        // Everything tied at this score turns positive together.
        while k < keys.len() && score(keys[k]) == threshold {
            if keys[k] & 1 == 1 {
                tp += 1;
            } else {
                fp += 1;
            }
            k += 1;
        }
        let d = distance(fp, tp);
        if d < best_distance {
            best_distance = d;
            best = (threshold, fp, tp);
        }
    }
    (best.0, best.1 as f32 / negatives as f32, best.2 as f32 / positives as f32)
}

/// `a·b` over the common length, in eight independent lanes so that the compiler vectorises it.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lanes = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (xa, xb) in ca.zip(cb) {
        for l in 0..8 {
            lanes[l] += xa[l] * xb[l];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of `dims` features in one buffer.
    fn flat(rows: &[&[f32]]) -> Vec<f32> {
        rows.iter().flat_map(|r| r.iter().copied()).collect()
    }

    fn accuracy(svm: &LinearSvm, features: &[f32], dims: usize, labels: &[bool]) -> f32 {
        let right = features.chunks_exact(dims).zip(labels).filter(|(x, &l)| (svm.decision(x) > 0.0) == l).count();
        right as f32 / labels.len() as f32
    }

    /// A synthetic problem: standard normal features, labels from a random true hyperplane with
    /// `noise` of them flipped.
    fn synthetic(n: usize, dims: usize, noise: f32, seed: u64) -> (Vec<f32>, Vec<bool>) {
        let mut rng = Rng::new(seed);
        let truth: Vec<f32> = (0..dims).map(|_| rng.normal()).collect();
        let features: Vec<f32> = (0..n * dims).map(|_| rng.normal()).collect();
        let labels = features.chunks_exact(dims).map(|x| (dot(&truth, x) + 0.3 > 0.0) != rng.chance(noise)).collect();
        (features, labels)
    }

    /// Primal objective `½(|w|² + b²) + Σ Cᵢ ξᵢ` in f64.
    fn primal(svm: &LinearSvm, features: &[f32], dims: usize, labels: &[bool], o: &SvmOptions) -> f64 {
        let reg = 0.5 * svm.weights.iter().chain([&svm.bias]).map(|&v| f64::from(v).powi(2)).sum::<f64>();
        let loss: f64 = features
            .chunks_exact(dims)
            .zip(labels)
            .map(|(x, &l)| {
                let c = f64::from(o.c * if l { o.positive_weight } else { o.negative_weight });
                let m = if l { 1.0 } else { -1.0 } * f64::from(svm.decision(x));
                let xi = (1.0 - m).max(0.0);
                c * match o.loss {
                    Loss::Hinge => xi,
                    Loss::SquaredHinge => xi * xi,
                }
            })
            .sum();
        reg + loss
    }

    /// Dual objective `Σ αᵢ - ½|Σ αᵢ yᵢ x̃ᵢ|² - ½ Σ Dᵢᵢ αᵢ²`, with `w` recomputed from `alpha`.
    fn dual(alpha: &[f64], features: &[f32], dims: usize, labels: &[bool], o: &SvmOptions) -> f64 {
        let mut w = vec![0.0f64; dims + 1];
        let mut penalty = 0.0;
        for ((x, &l), &a) in features.chunks_exact(dims).zip(labels).zip(alpha) {
            let ay = if l { a } else { -a };
            for (wj, &xj) in w.iter_mut().zip(x.iter().chain([&1.0])) {
                *wj += ay * f64::from(xj);
            }
            if o.loss == Loss::SquaredHinge {
                let c = f64::from(o.c * if l { o.positive_weight } else { o.negative_weight });
                penalty += 0.5 * (0.5 / c) * a * a;
            }
        }
        alpha.iter().sum::<f64>() - 0.5 * w.iter().map(|v| v * v).sum::<f64>() - penalty
    }

    #[test]
    fn the_hand_solved_problem_has_its_max_margin_solution() {
        // (1,1),(2,2) positive, (-1,-1),(-2,-2) negative. By symmetry b = 0; the support vectors are
        // (±1,±1) with α = 1/4 each (dual: max 2α - 4α²), so w = (½, ½): margin exactly 1 on them.
        let features = flat(&[&[1.0, 1.0], &[2.0, 2.0], &[-1.0, -1.0], &[-2.0, -2.0]]);
        let labels = [true, true, false, false];
        let options = SvmOptions { c: 10.0, loss: Loss::Hinge, epsilon: 1e-6, ..SvmOptions::default() };
        let (svm, report) = train(&features, 2, &labels, &options, &mut Rng::new(1)).unwrap();
        assert!(report.converged, "{report:?}");
        for (got, want) in svm.weights.iter().chain([&svm.bias]).zip([0.5, 0.5, 0.0]) {
            assert!((got - want).abs() < 1e-4, "{svm:?}");
        }
        // Squared hinge, C = 1: D = ½, dual max 2α - 4.5α², α = 2/9, w = (4/9, 4/9).
        let options = SvmOptions { epsilon: 1e-6, ..SvmOptions::default() };
        let (svm, _) = train(&features, 2, &labels, &options, &mut Rng::new(1)).unwrap();
        for (got, want) in svm.weights.iter().chain([&svm.bias]).zip([4.0 / 9.0, 4.0 / 9.0, 0.0]) {
            assert!((got - want).abs() < 1e-4, "{svm:?}");
        }
    }

    #[test]
    fn separable_data_is_classified_perfectly_with_the_right_sign() {
        for dims in [2usize, 3] {
            let mut rng = Rng::new(dims as u64);
            let normal: Vec<f32> = (0..dims).map(|_| rng.normal()).collect();
            let mut features = Vec::new();
            let mut labels = Vec::new();
            while labels.len() < 200 {
                let x: Vec<f32> = (0..dims).map(|_| rng.range(-3.0, 3.0)).collect();
                let s = dot(&normal, &x) - 0.5;
                if s.abs() > 0.3 {
                    labels.push(s > 0.0);
                    features.extend(x);
                }
            }
            let options = SvmOptions { c: 100.0, loss: Loss::Hinge, epsilon: 1e-3, ..SvmOptions::default() };
            let (svm, report) = train(&features, dims, &labels, &options, &mut Rng::new(5)).unwrap();
            assert!(report.converged);
            assert_eq!(accuracy(&svm, &features, dims, &labels), 1.0, "dims {dims}: {svm:?}");
            // The learned normal points the true normal's way.
            let cos = dot(&svm.weights, &normal) / (dot(&svm.weights, &svm.weights) * dot(&normal, &normal)).sqrt();
            assert!(cos > 0.95, "dims {dims}: cos {cos}");
        }
    }

    #[test]
    fn the_solution_meets_the_dual_kkt_conditions_and_closes_the_duality_gap() {
        let (dims, n) = (10, 300);
        let (features, labels) = synthetic(n, dims, 0.1, 11);
        for loss in [Loss::Hinge, Loss::SquaredHinge] {
            let options = SvmOptions {
                c: 0.5,
                positive_weight: 2.0,
                loss,
                epsilon: 1e-4,
                max_iterations: 100_000,
                ..SvmOptions::default()
            };
            let (svm, alpha, report) = solve(&features, dims, &labels, &options, &mut Rng::new(2));
            assert!(report.converged, "{loss:?}: {report:?}");
            let tol = 1e-3;
            for ((x, &l), &a) in features.chunks_exact(dims).zip(&labels).zip(&alpha) {
                let c = f64::from(options.c * if l { options.positive_weight } else { 1.0 });
                let m = if l { 1.0 } else { -1.0 } * f64::from(svm.decision(x));
                match loss {
                    // The hinge dual: 0 ≤ α ≤ C; interior ⇒ on the margin, 0 ⇒ outside, C ⇒ inside.
                    Loss::Hinge => {
                        assert!((0.0..=c).contains(&a));
                        if a == 0.0 {
                            assert!(m >= 1.0 - tol, "α = 0 but margin {m}");
                        } else if a == c {
                            assert!(m <= 1.0 + tol, "α = C but margin {m}");
                        } else {
                            assert!((m - 1.0).abs() < tol, "0 < α < C but margin {m}");
                        }
                    }
                    // The squared hinge dual: gradient m - 1 + α/(2C) is 0 when α > 0, ≥ 0 when α = 0.
                    Loss::SquaredHinge => {
                        let g = m - 1.0 + a / (2.0 * c);
                        if a == 0.0 {
                            assert!(g >= -tol, "α = 0 but gradient {g}");
                        } else {
                            assert!(g.abs() < tol, "α > 0 but gradient {g}");
                        }
                    }
                }
            }
            // Weak duality: P(w) ≥ P* ≥ D(α), so a small gap puts P(w) within it of the optimum.
            let (p, d) =
                (primal(&svm, &features, dims, &labels, &options), dual(&alpha, &features, dims, &labels, &options));
            assert!(p >= d - 1e-6 * p.abs(), "{loss:?}: P {p} < D {d}");
            assert!((p - d) / p < 1e-3, "{loss:?}: gap {} of {p}", p - d);
        }
    }

    #[test]
    fn the_default_tolerance_is_within_one_percent_of_the_optimum() {
        let (dims, n) = (36, 1000);
        let (features, labels) = synthetic(n, dims, 0.1, 12);
        for loss in [Loss::Hinge, Loss::SquaredHinge] {
            let options = SvmOptions { loss, ..SvmOptions::default() };
            let (svm, alpha, report) = solve(&features, dims, &labels, &options, &mut Rng::new(3));
            assert!(report.converged);
            let (p, d) =
                (primal(&svm, &features, dims, &labels, &options), dual(&alpha, &features, dims, &labels, &options));
            assert!((p - d) / p < 0.01, "{loss:?}: gap {} of {p} after {report:?}", p - d);
        }
    }

    #[test]
    fn a_seed_reproduces_the_model_and_another_seed_visits_in_another_order() {
        let (features, labels) = synthetic(400, 20, 0.1, 13);
        let options = SvmOptions::default();
        let a = train(&features, 20, &labels, &options, &mut Rng::new(4)).unwrap();
        let b = train(&features, 20, &labels, &options, &mut Rng::new(4)).unwrap();
        assert_eq!(a, b);
        let c = train(&features, 20, &labels, &options, &mut Rng::new(5)).unwrap();
        assert_ne!(a.0, c.0);
    }

    #[test]
    fn a_heavier_class_pushes_the_boundary_toward_the_lighter_one() {
        // Overlapping 1D classes: positives around +1, negatives around -1.
        let mut rng = Rng::new(6);
        let labels: Vec<bool> = (0..400).map(|i| i % 2 == 0).collect();
        let features: Vec<f32> = labels.iter().map(|&l| if l { 1.0 } else { -1.0 } + rng.normal()).collect();
        let at = |positive_weight, negative_weight| {
            let options = SvmOptions { positive_weight, negative_weight, epsilon: 1e-3, ..SvmOptions::default() };
            let (svm, _) = train(&features, 1, &labels, &options, &mut Rng::new(7)).unwrap();
            // Where w x + b = 0, and the fraction called positive.
            let boundary = -svm.bias / svm.weights[0];
            let called = features.iter().filter(|&&x| svm.decision(&[x]) > 0.0).count();
            (boundary, called)
        };
        let (even, even_called) = at(1.0, 1.0);
        let (heavy_pos, pos_called) = at(10.0, 1.0);
        let (heavy_neg, neg_called) = at(1.0, 10.0);
        assert!(even.abs() < 0.3, "{even}");
        assert!(heavy_pos < even - 0.3 && pos_called > even_called, "{heavy_pos} vs {even}");
        assert!(heavy_neg > even + 0.3 && neg_called < even_called, "{heavy_neg} vs {even}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let o = SvmOptions::default();
        let rng = &mut Rng::new(0);
        let x = [0.0, 1.0, 2.0, 3.0];
        let l = [true, false];
        let name = |r: Result<(LinearSvm, TrainReport)>| match r {
            Err(Error::InvalidOption { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(train(&x, 0, &l, &o, rng)), "dims");
        assert_eq!(name(train(&x, 3, &l, &o, rng)), "features.len()");
        assert_eq!(name(train(&x, usize::MAX, &l, &o, rng)), "features.len()");
        assert_eq!(name(train(&x, 2, &[true, true], &o, rng)), "labels");
        assert_eq!(name(train(&[], 2, &[], &o, rng)), "labels");
        assert_eq!(name(train(&[0.0, f32::NAN, 2.0, 3.0], 2, &l, &o, rng)), "features");
        assert_eq!(name(train(&[0.0, f32::INFINITY, 2.0, 3.0], 2, &l, &o, rng)), "features");
        for c in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert_eq!(name(train(&x, 2, &l, &SvmOptions { c, ..o.clone() }, rng)), "c");
        }
        assert_eq!(name(train(&x, 2, &l, &SvmOptions { positive_weight: 0.0, ..o.clone() }, rng)), "positive_weight");
        assert_eq!(name(train(&x, 2, &l, &SvmOptions { negative_weight: -2.0, ..o.clone() }, rng)), "negative_weight");
        assert_eq!(
            name(train(&x, 2, &l, &SvmOptions { c: 1e30, positive_weight: 1e30, ..o.clone() }, rng)),
            "c * positive_weight"
        );
        assert_eq!(name(train(&x, 2, &l, &SvmOptions { epsilon: 0.0, ..o.clone() }, rng)), "epsilon");
        assert_eq!(name(train(&x, 2, &l, &SvmOptions { max_iterations: 0, ..o.clone() }, rng)), "max_iterations");
        // The smallest valid problem trains.
        assert!(train(&x, 2, &l, &o, rng).is_ok());
    }

    #[test]
    fn hitting_the_iteration_cap_is_reported() {
        let (features, labels) = synthetic(300, 10, 0.2, 14);
        let options =
            SvmOptions { loss: Loss::Hinge, c: 100.0, epsilon: 1e-6, max_iterations: 2, ..SvmOptions::default() };
        let (_, report) = train(&features, 10, &labels, &options, &mut Rng::new(8)).unwrap();
        assert_eq!(report, TrainReport { iterations: 2, converged: false });
    }

    #[test]
    fn the_avx2_build_gives_the_same_bits_as_the_baseline_build() {
        // On a CPU with AVX2, `solve` runs the AVX2 build; `solve_body` here is the SSE2 one.
        for dims in [36usize, 81, 13] {
            let (features, labels) = synthetic(600, dims, 0.1, 20 + dims as u64);
            for loss in [Loss::Hinge, Loss::SquaredHinge] {
                let o = SvmOptions { loss, c: 0.3, positive_weight: 1.7, ..SvmOptions::default() };
                let a = solve(&features, dims, &labels, &o, &mut Rng::new(4));
                let b = solve_body::<true>(&features, dims, &labels, &o, &mut Rng::new(4));
                assert_eq!(a, b, "{dims} {loss:?}");
            }
        }
    }

    #[test]
    fn shrinking_reaches_the_solution_without_shrinking() {
        let (dims, n) = (20, 800);
        let (features, labels) = synthetic(n, dims, 0.15, 21);
        for loss in [Loss::Hinge, Loss::SquaredHinge] {
            let o = SvmOptions { loss, epsilon: 1e-4, max_iterations: 100_000, ..SvmOptions::default() };
            let (shrunk, alpha_s, report_s) = solve_body::<true>(&features, dims, &labels, &o, &mut Rng::new(6));
            let (full, alpha_f, report_f) = solve_body::<false>(&features, dims, &labels, &o, &mut Rng::new(6));
            assert!(report_s.converged && report_f.converged, "{report_s:?} {report_f:?}");
            // The same optimum (the primal is strictly convex, so w is unique): weights and
            // objective agree to the tolerance.
            for (a, b) in shrunk.weights.iter().chain([&shrunk.bias]).zip(full.weights.iter().chain([&full.bias])) {
                assert!((a - b).abs() < 2e-3 * (1.0 + b.abs()), "{loss:?}: {a} vs {b}");
            }
            let (ps, pf) = (primal(&shrunk, &features, dims, &labels, &o), primal(&full, &features, dims, &labels, &o));
            assert!((ps - pf).abs() < 1e-4 * pf, "{loss:?}: {ps} vs {pf}");
            let (ds, df) = (dual(&alpha_s, &features, dims, &labels, &o), dual(&alpha_f, &features, dims, &labels, &o));
            assert!((ds - df).abs() < 1e-4 * df.abs(), "{loss:?}: {ds} vs {df}");
        }
    }

    #[test]
    fn roc_threshold_agrees_with_a_plain_sort_on_random_scores() {
        // The reference: a stable sort on the scores, then the same sweep.
        fn reference(scores: &[f32], labels: &[bool]) -> (f32, f32, f32) {
            let mut pairs: Vec<(f32, bool)> =
                scores.iter().zip(labels).filter(|(s, _)| !s.is_nan()).map(|(&s, &l)| (s, l)).collect();
            pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
            let positives = labels.iter().filter(|&&l| l).count().max(1) as f64;
            let negatives = labels.iter().filter(|&&l| !l).count().max(1) as f64;
            let mut best_d = (positives * negatives).powi(2);
            let (mut best, mut tp, mut fp, mut k) = ((f32::INFINITY, 0.0, 0.0), 0u32, 0u32, 0);
            while k < pairs.len() {
                let t = pairs[k].0;
                while k < pairs.len() && pairs[k].0 == t {
                    if pairs[k].1 {
                        tp += 1;
                    } else {
                        fp += 1;
                    }
                    k += 1;
                }
                // Compared exactly (in f64, exact for these counts): ties are ties.
                let (a, b) = (f64::from(fp) * positives, (positives - f64::from(tp)) * negatives);
                let d = a * a + b * b;
                if d < best_d {
                    (best_d, best) = (d, (t, fp as f32 / negatives as f32, tp as f32 / positives as f32));
                }
            }
            best
        }
        let mut rng = Rng::new(30);
        for case in 0..200 {
            let n = 1 + rng.below(300) as usize;
            // Few distinct values in some cases (ties), signed zeros, infinities and NaNs.
            let levels = if case % 3 == 0 { 5 } else { 1 << 20 };
            let scores: Vec<f32> = (0..n)
                .map(|_| match rng.below(50) {
                    0 => f32::NAN,
                    1 => -0.0,
                    2 => 0.0,
                    3 => f32::NEG_INFINITY,
                    4 => f32::INFINITY,
                    _ => (rng.below(levels) as f32 / levels as f32 - 0.5) * 10.0,
                })
                .collect();
            let labels: Vec<bool> = scores
                .iter()
                .map(|&s| if s.is_finite() && s > 0.0 { rng.chance(0.8) } else { rng.chance(0.3) })
                .collect();
            let (got, want) = (roc_threshold(&scores, &labels), reference(&scores, &labels));
            assert!(
                got.0.to_bits() == want.0.to_bits() && got.1 == want.1 && got.2 == want.2,
                "case {case}: {got:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn roc_threshold_picks_the_point_nearest_the_corner() {
        // Sorted: 0.9+ 0.8+ 0.7- 0.6+ 0.5- 0.4- 0.3+ 0.1-  (4 positives, 4 negatives).
        let scores = [0.5, 0.9, 0.3, 0.7, 0.1, 0.8, 0.6, 0.4];
        let labels = [false, true, true, false, false, true, true, false];
        // Candidates (FPR, TPR): 0.9 (0, ¼) d²=.5625; 0.8 (0, ½) .25; 0.7 (¼, ½) .3125;
        // 0.6 (¼, ¾) .125; 0.5 (½, ¾) .3125; 0.4 (¾, ¾); 0.3 (¾, 1); 0.1 (1, 1).
        assert_eq!(roc_threshold(&scores, &labels), (0.6, 0.25, 0.75));
        // Perfectly separated: the lowest positive score, no false positives.
        assert_eq!(roc_threshold(&[3.0, -1.0, 2.0, -2.0], &[true, false, true, false]), (2.0, 0.0, 1.0));
        // Tied scores turn positive together: 1.0 takes (½, 1) d² .25 against (0, 0) d² 1.
        assert_eq!(roc_threshold(&[1.0, 1.0, 1.0, 0.0], &[true, true, false, false]), (1.0, 0.5, 1.0));
        // Scores that rank negatives first: calling nothing positive is best.
        assert_eq!(roc_threshold(&[0.0, 1.0], &[true, false]), (f32::INFINITY, 0.0, 0.0));
        assert_eq!(roc_threshold(&[], &[]), (f32::INFINITY, 0.0, 0.0));
    }

    #[test]
    fn training_time_on_rejector_sized_problems() {
        // 4,000 examples with a true linear boundary and 10 % label noise, at the HOG block sizes'
        // extremes. Printed for `cargo test --release --features train --lib svm -- --nocapture`.
        for dims in [36usize, 324] {
            let (features, labels) = synthetic(4000, dims, 0.1, dims as u64);
            // HOG block descriptors are L2-normalised; scale rows likewise so C means what it will.
            let features: Vec<f32> = features
                .chunks_exact(dims)
                .flat_map(|x| {
                    let norm = dot(x, x).sqrt();
                    x.iter().map(move |v| v / norm).collect::<Vec<_>>()
                })
                .collect();
            for loss in [Loss::SquaredHinge, Loss::Hinge] {
                let options = SvmOptions { loss, ..SvmOptions::default() };
                let start = std::time::Instant::now();
                let (svm, report) = train(&features, dims, &labels, &options, &mut Rng::new(9)).unwrap();
                let elapsed = start.elapsed();
                let acc = accuracy(&svm, &features, dims, &labels);
                println!("svm 4000 x {dims} {loss:?}: {elapsed:?}, {report:?}, training accuracy {acc:.3}");
                assert!(report.converged);
                assert!(acc > 0.8, "{acc}");
            }
        }
    }
}
