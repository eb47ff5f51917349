//! The Relevance Vector Machine for regression (Tipping 2001), trained by the fast marginal-likelihood
//! algorithm of Tipping and Faul (2003), extended to D outputs that share their sparsity: one
//! precision α_i per basis function for every output, one noise precision β. It learns the weights
//! of the torus regressors (thesis sect. 5.2, [`crate::regress`]).
//!
//! # The algorithm
//!
//! Targets are centred (the means become the bias) and basis columns scaled to unit length. With
//! the active set A, Σ = (diag α_A + β Φ_Aᵀ Φ_A)⁻¹ and μ = β Σ Φ_Aᵀ T. For every candidate i:
//!
//! ```text
//!   S_i  = β φ_iᵀφ_i − β² φ_iᵀ Φ_A Σ Φ_Aᵀ φ_i         Q_id = β φ_iᵀ t_d − β² φ_iᵀ Φ_A Σ Φ_Aᵀ t_d
//!   s_i, q_id = S_i, Q_id outside A;  α_i S_i / (α_i − S_i), α_i Q_id / (α_i − S_i) inside it
//!   ℓ_i(α) = ½ [D ln(α / (α + s_i)) + Σ_d q_id² / (α + s_i)]     (i's share of the log evidence)
//! ```
//!
//! ℓ_i is largest at α = D s_i² / (Σ_d q_id² − D s_i) when Σ_d q_id² > D s_i, and at α = ∞
//! (basis i out) otherwise; with D = 1 these are Tipping and Faul's eqs. The step that raises the
//! evidence most (add, re-estimate or delete one basis function) is taken, Σ and μ are recomputed,
//! and every few steps β is re-estimated from the residual: β = D (N − Σ γ_i) / ‖T − Φ_A μ‖² with
//! γ_i = 1 − α_i Σ_ii. It stops when no step gains more than the tolerance.
//!
//! Everything is dense `f64`: the problems here have at most a few thousand basis functions.

use crate::error::{Error, Result};

/// Settings of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct RvmOptions {
    /// The most steps (one add, re-estimate or delete each).
    pub max_steps: usize,
    /// Stop when the best step raises the log evidence by less than this.
    pub tolerance: f64,
    /// Re-estimate β every this many steps (0: keep the initial β).
    pub noise_every: usize,
    /// The initial noise variance as a fraction of the targets' variance.
    pub initial_noise_fraction: f64,
    /// The smallest noise variance β may reach, as a fraction of the targets' variance: noiseless
    /// targets (a mean cycle) otherwise drive β up until every basis function is relevant and the
    /// precisions crawl for thousands of steps.
    pub min_noise_fraction: f64,
    /// Re-estimate every relevant α at each step (MacKay's update at once, as in Tipping 2001),
    /// besides the one addition or deletion that gains most; without it, only the single best action
    /// of any kind is taken per step (Tipping and Faul's sequential scheme). Per step the work is
    /// the same, and many hundreds of relevance vectors converge in tens of steps instead of
    /// thousands.
    pub parallel_reestimate: bool,
    /// Subtract the targets' means first (they become the bias); without it the bias is 0 and the
    /// basis alone must model the mean.
    pub centre_targets: bool,
}

impl Default for RvmOptions {
    fn default() -> Self {
        Self {
            max_steps: 5000,
            tolerance: 1e-6,
            noise_every: 5,
            initial_noise_fraction: 0.01,
            min_noise_fraction: 1e-4,
            parallel_reestimate: true,
            centre_targets: true,
        }
    }
}

/// A trained RVM: `y(x) = bias + Σ_k weights[k] φ_{relevant[k]}(x)` in the caller's basis (not the
/// unit-length one used inside).
#[derive(Debug, Clone, PartialEq)]
pub struct RvmFit {
    /// The basis functions kept (indices into the caller's columns), increasing.
    pub relevant: Vec<usize>,
    /// Row-major, one row of D weights per relevant basis function.
    pub weights: Vec<f64>,
    /// The target means.
    pub bias: Vec<f64>,
    /// The noise variance 1/β at the end.
    pub noise_var: f64,
    /// Steps taken.
    pub steps: usize,
    /// Whether it stopped on the tolerance (not on `max_steps`).
    pub converged: bool,
}

fn invalid(name: &'static str, value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name, value, expected }
}

/// Lower-triangular Cholesky factor of the symmetric positive-definite `a` (n x n, row-major), or
/// `None` if it is not positive definite to working precision.
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// The inverse of `a = L Lᵀ` from its Cholesky factor.
fn inverse_from_cholesky(l: &[f64], n: usize) -> Vec<f64> {
    // L⁻¹ by forward substitution, then A⁻¹ = L⁻ᵀ L⁻¹.
    let mut li = vec![0.0; n * n];
    for c in 0..n {
        for i in c..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                s -= l[i * n + k] * li[k * n + c];
            }
            li[i * n + c] = s / l[i * n + i];
        }
    }
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = 0.0;
            for k in i..n {
                s += li[k * n + i] * li[k * n + j];
            }
            inv[i * n + j] = s;
            inv[j * n + i] = s;
        }
    }
    inv
}

/// ℓ_i(α), basis i's share of the log evidence (module docs).
fn share(alpha: f64, s: f64, q2: f64, d: f64) -> f64 {
    0.5 * (d * (alpha / (alpha + s)).ln() + q2 / (alpha + s))
}

/// Takes one step on basis function `i`: sets its α (adding it if it is out), or deletes it
/// (`None`).
fn apply(active: &mut Vec<usize>, alpha: &mut Vec<f64>, in_active: &mut [usize], i: usize, new_alpha: Option<f64>) {
    let here = in_active[i];
    match (here != usize::MAX, new_alpha) {
        (true, Some(a)) => alpha[here] = a,
        (false, Some(a)) => {
            in_active[i] = active.len();
            active.push(i);
            alpha.push(a);
        }
        (true, None) => {
            active.remove(here);
            alpha.remove(here);
            in_active[i] = usize::MAX;
            for (r, &j) in active.iter().enumerate() {
                in_active[j] = r;
            }
        }
        // A candidate outside the model is only ever added; nothing to do.
        (false, None) => {}
    }
}

/// Solves `L y = b` in place (forward substitution; `L` lower-triangular, row-major m x m).
fn forward(l: &[f64], m: usize, y: &mut [f64]) {
    for i in 0..m {
        let row = &l[i * m..i * m + i];
        let s: f64 = row.iter().zip(&y[..i]).map(|(a, b)| a * b).sum();
        y[i] = (y[i] - s) / l[i * m + i];
    }
}

/// Solves `Lᵀ x = y` in place (back substitution).
fn backward(l: &[f64], m: usize, x: &mut [f64]) {
    for i in (0..m).rev() {
        x[i] /= l[i * m + i];
        let xi = x[i];
        for (k, v) in x[..i].iter_mut().enumerate() {
            *v -= l[i * m + k] * xi;
        }
    }
}

/// The Cholesky factor L of Σ⁻¹ = diag α + β G_AA and μ = β Σ P_A for the active set. Σ itself
/// is never formed: `φᵀ Σ φ = ‖L⁻¹ φ‖²`.
fn posterior(
    active: &[usize],
    alpha: &[f64],
    beta: f64,
    (g, basis): (&[f64], usize),
    (p, outputs): (&[f64], usize),
) -> Result<(Vec<f64>, Vec<f64>)> {
    let m = active.len();
    let mut a = vec![0.0; m * m];
    for (r, &i) in active.iter().enumerate() {
        for (c, &j) in active.iter().enumerate() {
            a[r * m + c] = beta * g[i * basis + j];
        }
        a[r * m + r] += alpha[r];
    }
    let l = cholesky(&a, m)
        .ok_or_else(|| invalid("rvm", "an ill-conditioned posterior".into(), "a well-conditioned basis"))?;
    let mut mu = vec![0.0; m * outputs];
    let mut col = vec![0.0; m];
    for k in 0..outputs {
        for (c, &j) in col.iter_mut().zip(active) {
            *c = beta * p[j * outputs + k];
        }
        forward(&l, m, &mut col);
        backward(&l, m, &mut col);
        for (r, v) in col.iter().enumerate() {
            mu[r * outputs + k] = *v;
        }
    }
    Ok((l, mu))
}

/// Fits an RVM to `targets` (N x D, row-major) on the basis `phi` (N x B, row-major: the value of
/// basis function b at sample n is `phi[n * B + b]`).
///
/// # Errors
/// [`Error::InvalidOption`] for sizes that do not match, no samples, non-finite values, a basis
/// without a non-zero column, constant targets, or options out of range.
pub fn fit(phi: &[f64], basis: usize, targets: &[f64], outputs: usize, options: &RvmOptions) -> Result<RvmFit> {
    if basis == 0 || outputs == 0 || phi.len() % basis != 0 {
        return Err(invalid("basis", format!("{} values for {basis} columns", phi.len()), "an N x B matrix, B > 0"));
    }
    let n = phi.len() / basis;
    if n == 0 || targets.len() != n * outputs {
        return Err(invalid(
            "targets",
            format!("{} values for {n} samples x {outputs} outputs", targets.len()),
            "an N x D matrix matching the basis",
        ));
    }
    if !phi.iter().chain(targets).all(|v| v.is_finite()) {
        return Err(invalid("rvm data", "a non-finite value".into(), "finite basis and targets"));
    }
    let o = options;
    if !(o.tolerance.is_finite()
        && o.tolerance > 0.0
        && o.initial_noise_fraction > 0.0
        && o.min_noise_fraction > 0.0
        && o.max_steps > 0)
    {
        return Err(invalid("rvm options", format!("{o:?}"), "positive tolerance, noise fraction and steps"));
    }
    let d = outputs as f64;
    // Centre the targets.
    let mut bias = vec![0.0; outputs];
    if o.centre_targets {
        for row in targets.chunks_exact(outputs) {
            for (b, t) in bias.iter_mut().zip(row) {
                *b += t / n as f64;
            }
        }
    }
    let t: Vec<f64> = targets.chunks_exact(outputs).flat_map(|row| row.iter().zip(&bias).map(|(t, b)| t - b)).collect();
    let t2: f64 = t.iter().map(|v| v * v).sum();
    if t2 <= 0.0 {
        return Err(invalid("targets", "constant".into(), "targets that vary"));
    }
    // Column norms; unit columns inside.
    let mut norms = vec![0.0; basis];
    for row in phi.chunks_exact(basis) {
        for (s, v) in norms.iter_mut().zip(row) {
            *s += v * v;
        }
    }
    for s in &mut norms {
        *s = s.sqrt();
    }
    let usable: Vec<bool> = norms.iter().map(|&s| s > 1e-12).collect();
    if !usable.iter().any(|&u| u) {
        return Err(invalid("basis", "all columns zero".into(), "at least one non-zero basis column"));
    }
    let col = |r: usize, b: usize| if usable[b] { phi[r * basis + b] / norms[b] } else { 0.0 };
    // G = Φᵀ Φ and P = Φᵀ T on unit columns.
    let mut g = vec![0.0; basis * basis];
    let mut p = vec![0.0; basis * outputs];
    let mut row_unit = vec![0.0; basis];
    for r in 0..n {
        for (b, v) in row_unit.iter_mut().enumerate() {
            *v = col(r, b);
        }
        let tr = &t[r * outputs..(r + 1) * outputs];
        for i in 0..basis {
            let vi = row_unit[i];
            if vi == 0.0 {
                continue;
            }
            let gi = &mut g[i * basis..(i + 1) * basis];
            for (gij, vj) in gi[..=i].iter_mut().zip(&row_unit[..=i]) {
                *gij += vi * vj;
            }
            for (pd, td) in p[i * outputs..(i + 1) * outputs].iter_mut().zip(tr) {
                *pd += vi * td;
            }
        }
    }
    for i in 0..basis {
        for j in 0..i {
            g[j * basis + i] = g[i * basis + j];
        }
    }
    let variance = t2 / (n as f64 * d);
    let mut beta = 1.0 / (o.initial_noise_fraction * variance);
    let beta_max = 1.0 / (o.min_noise_fraction * variance);

    // The first basis function: the best-aligned with the targets.
    let q2_of = |i: usize| p[i * outputs..(i + 1) * outputs].iter().map(|v| v * v).sum::<f64>();
    let first = (0..basis).filter(|&i| usable[i]).max_by(|&a, &b| q2_of(a).total_cmp(&q2_of(b))).unwrap_or(0);
    let mut active: Vec<usize> = vec![first];
    let mut alpha: Vec<f64> = {
        let q2 = q2_of(first);
        let a = d / (q2 - d / beta);
        vec![if a.is_finite() && a > 0.0 { a } else { 1e-3 }]
    };
    let mut in_active = vec![usize::MAX; basis];
    in_active[first] = 0;

    let mut steps = 0;
    let mut converged = false;
    while steps < o.max_steps {
        steps += 1;
        let m = active.len();
        let (l, mu) = posterior(&active, &alpha, beta, (&g, basis), (&p, outputs))?;
        // Noise re-estimation.
        if o.noise_every > 0 && steps % o.noise_every == 0 {
            // ‖T − Φ_A μ‖² = ‖T‖² − 2 Σ μ·P_A + tr(μᵀ G_AA μ).
            let mut e2 = t2;
            for (r, &i) in active.iter().enumerate() {
                for k in 0..outputs {
                    e2 -= 2.0 * mu[r * outputs + k] * p[i * outputs + k];
                }
                for (c, &j) in active.iter().enumerate() {
                    let gij = g[i * basis + j];
                    for k in 0..outputs {
                        e2 += mu[r * outputs + k] * gij * mu[c * outputs + k];
                    }
                }
            }
            let sigma = inverse_from_cholesky(&l, m);
            let gamma: f64 = (0..m).map(|r| 1.0 - alpha[r] * sigma[r * m + r]).sum();
            let dof = (n as f64 - gamma).max(1e-3);
            if e2 > 0.0 {
                beta = (d * dof / e2).min(beta_max);
            } else {
                beta = beta_max;
            }
            // Σ and μ depend on β: recompute them before the next step's factors.
            continue;
        }
        // S and Q for every candidate, from its row of G_{·A} (gathered contiguously) times Σ and μ.
        let mut best: Option<(f64, usize, Option<f64>)> = None;
        let mut best_structural: Option<(f64, usize, Option<f64>)> = None;
        let mut reestimated = vec![f64::NAN; m];
        let mut structural = f64::NEG_INFINITY;
        let mut max_dlog = 0.0f64;
        let mut ga = vec![0.0; m];
        let mut z = vec![0.0; m];
        let mut q = vec![0.0; outputs];
        for i in 0..basis {
            if !usable[i] {
                continue;
            }
            let gi = &g[i * basis..(i + 1) * basis];
            for (v, &j) in ga.iter_mut().zip(&active) {
                *v = gi[j];
            }
            q.copy_from_slice(&p[i * outputs..(i + 1) * outputs]);
            for (r, &c) in ga.iter().enumerate() {
                // Q_i = β (P_i − G_iA μ).
                for (qv, mv) in q.iter_mut().zip(&mu[r * outputs..(r + 1) * outputs]) {
                    *qv -= c * mv;
                }
            }
            // φ_iᵀ Φ_A Σ Φ_Aᵀ φ_i = ‖L⁻¹ G_Ai‖².
            z.copy_from_slice(&ga);
            forward(&l, m, &mut z);
            let quad: f64 = z.iter().map(|v| v * v).sum();
            let big_s = beta * gi[i] - beta * beta * quad;
            let here = in_active[i];
            let ai = if here != usize::MAX { alpha[here] } else { f64::INFINITY };
            let (s, scale) =
                if here != usize::MAX { (ai * big_s / (ai - big_s), ai / (ai - big_s)) } else { (big_s, 1.0) };
            let q2: f64 = q.iter().map(|v| (beta * scale * v).powi(2)).sum();
            let theta = q2 - d * s;
            let (gain, new_alpha) = if theta > 0.0 {
                let a_new = d * s * s / theta;
                if here != usize::MAX {
                    max_dlog = max_dlog.max((a_new / ai).ln().abs());
                    reestimated[here] = a_new;
                    (share(a_new, s, q2, d) - share(ai, s, q2, d), Some(a_new))
                } else {
                    let g = share(a_new, s, q2, d);
                    structural = structural.max(g);
                    (g, Some(a_new))
                }
            } else if here != usize::MAX && m > 1 {
                let g = -share(ai, s, q2, d);
                structural = structural.max(g);
                (g, None)
            } else {
                continue;
            };
            if gain.is_finite() && best.is_none_or(|(g0, _, _)| gain > g0) {
                best = Some((gain, i, new_alpha));
            }
            let is_structural = here == usize::MAX || new_alpha.is_none();
            if is_structural && gain.is_finite() && best_structural.is_none_or(|(g0, _, _)| gain > g0) {
                best_structural = Some((gain, i, new_alpha));
            }
        }
        if o.parallel_reestimate {
            if structural < o.tolerance && max_dlog < 1e-3 {
                converged = true;
                break;
            }
            for (a, &r) in alpha.iter_mut().zip(&reestimated) {
                if r.is_finite() {
                    *a = r;
                }
            }
            match best_structural {
                Some((gain, i, new_alpha)) if gain >= o.tolerance => {
                    apply(&mut active, &mut alpha, &mut in_active, i, new_alpha);
                }
                _ => {}
            }
            continue;
        }
        let Some((gain, i, new_alpha)) = best else {
            converged = true;
            break;
        };
        // Converged: no addition or deletion gains, and no precision would move by 0.1 % or more
        // (the criterion of Tipping's SparseBayes).
        if gain < o.tolerance || (structural < o.tolerance && max_dlog < 1e-3) {
            converged = true;
            break;
        }
        apply(&mut active, &mut alpha, &mut in_active, i, new_alpha);
    }
    let m = active.len();
    let (_, mu) = posterior(&active, &alpha, beta, (&g, basis), (&p, outputs))?;
    // Back to the caller's basis, sorted by index.
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by_key(|&r| active[r]);
    let relevant: Vec<usize> = order.iter().map(|&r| active[r]).collect();
    let mut weights = Vec::with_capacity(m * outputs);
    for &r in &order {
        let s = norms[active[r]];
        weights.extend(mu[r * outputs..(r + 1) * outputs].iter().map(|w| w / s));
    }
    Ok(RvmFit { relevant, weights, bias, noise_var: 1.0 / beta, steps, converged })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gaussian_basis(xs: &[f64], centres: &[f64], gamma: f64) -> Vec<f64> {
        xs.iter().flat_map(|x| centres.iter().map(move |c| (-gamma * (x - c).powi(2)).exp())).collect()
    }

    fn predict(fit: &RvmFit, row: &[f64], outputs: usize) -> Vec<f64> {
        let mut y = fit.bias.clone();
        for (k, &b) in fit.relevant.iter().enumerate() {
            for (yd, w) in y.iter_mut().zip(&fit.weights[k * outputs..(k + 1) * outputs]) {
                *yd += w * row[b];
            }
        }
        y
    }

    /// Tipping's sinc example: 100 noisy samples of sinc(x) on [-10, 10], one Gaussian per sample.
    #[test]
    fn sinc_is_fitted_sparsely_within_the_noise() {
        let mut rng = crate::rng::Rng::new(7);
        let xs: Vec<f64> = (0..100).map(|i| -10.0 + 20.0 * i as f64 / 99.0).collect();
        let sinc = |x: f64| if x == 0.0 { 1.0 } else { x.sin() / x };
        let ys: Vec<f64> = xs.iter().map(|&x| sinc(x) + 0.1 * f64::from(rng.normal())).collect();
        let phi = gaussian_basis(&xs, &xs, 0.25);
        let fit = fit(&phi, xs.len(), &ys, 1, &RvmOptions::default()).unwrap();
        assert!(fit.converged);
        assert!(fit.relevant.len() < 20, "{} relevance vectors", fit.relevant.len());
        // Error against the clean function on a fine grid.
        let grid: Vec<f64> = (0..400).map(|i| -10.0 + 20.0 * i as f64 / 399.0).collect();
        let rows = gaussian_basis(&grid, &xs, 0.25);
        let rms = (grid
            .iter()
            .enumerate()
            .map(|(i, &x)| (predict(&fit, &rows[i * xs.len()..(i + 1) * xs.len()], 1)[0] - sinc(x)).powi(2))
            .sum::<f64>()
            / grid.len() as f64)
            .sqrt();
        assert!(rms < 0.05, "rms {rms}");
        // The noise level is recovered to within a factor of 2.
        let sd = fit.noise_var.sqrt();
        assert!((0.05..0.2).contains(&sd), "noise sd {sd}");
    }

    /// Two outputs share their relevance vectors: an exact combination of two basis functions is
    /// recovered with those two (uncentred, so no constant has to be modelled).
    #[test]
    fn multi_output_recovers_a_sparse_combination() {
        let xs: Vec<f64> = (0..60).map(|i| i as f64 / 6.0).collect();
        let phi = gaussian_basis(&xs, &xs, 1.0);
        let b = xs.len();
        // y0 = 2 φ_10 − φ_40, y1 = φ_10 + φ_40.
        let ys: Vec<f64> = (0..xs.len())
            .flat_map(|r| {
                let (a, c) = (phi[r * b + 10], phi[r * b + 40]);
                [2.0 * a - c, a + c]
            })
            .collect();
        let options =
            RvmOptions { tolerance: 1e-9, min_noise_fraction: 1e-12, centre_targets: false, ..RvmOptions::default() };
        let fit = fit(&phi, b, &ys, 2, &options).unwrap();
        for r in 0..xs.len() {
            let y = predict(&fit, &phi[r * b..(r + 1) * b], 2);
            assert!((y[0] - ys[2 * r]).abs() < 1e-3 && (y[1] - ys[2 * r + 1]).abs() < 1e-3, "row {r}: {y:?}");
        }
        assert_eq!(fit.relevant, [10, 40]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let o = RvmOptions::default();
        assert!(fit(&[1.0, 2.0, 3.0], 2, &[1.0], 1, &o).is_err());
        assert!(fit(&[1.0, 2.0], 2, &[1.0, 2.0], 1, &o).is_err());
        assert!(fit(&[1.0, f64::NAN], 1, &[1.0, 2.0], 1, &o).is_err());
        assert!(fit(&[1.0, 2.0], 1, &[3.0, 3.0], 1, &o).is_err());
        assert!(fit(&[0.0, 0.0], 1, &[1.0, 2.0], 1, &o).is_err());
        assert!(fit(&[1.0, 2.0], 1, &[1.0, 2.0], 1, &RvmOptions { tolerance: 0.0, ..o }).is_err());
    }
}
