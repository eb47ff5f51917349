//! Kernel regression from the pose-viewpoint torus (thesis sect. 5.2, eqs. 5.2 and 5.5): a
//! prediction `y = b + W Φ(x)` with Gaussian radial basis functions `Φ_i(x) = exp(-γ |x - c_i|²)`
//! centred at the relevance vectors `c_i` (torus points in R³, [`crate::torus::torus_point`]) that
//! a Relevance Vector Machine kept (`crate::train::rvm`, native training only).
//!
//! This is the run-time half, in the wasm-safe core: evaluation writes into a caller's buffer and
//! allocates nothing, so the particle filter can call it for every particle of every frame.

use crate::error::{Error, Result};

/// The most relevance vectors one regressor may keep (the training points of one view's cycle are
/// 100, of the whole torus 800; an RVM keeps a fraction of them).
pub const MAX_CENTRES: usize = 4096;

/// The most outputs of one regressor: 13 x 3 joint coordinates for the pose, 2 x (landmarks +
/// 13 joints) for a silhouette; 1024 leaves room for 499 landmarks.
pub const MAX_OUTPUTS: usize = 1024;

/// A validated RBF regressor from R³ to R^D.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfRegressor {
    gamma: f32,
    centres: Vec<[f32; 3]>,
    bias: Vec<f32>,
    /// Row-major, one row of `outputs` weights per centre.
    weights: Vec<f32>,
}

fn invalid(name: &'static str, value: String, expected: &'static str) -> Error {
    Error::InvalidOption { name, value, expected }
}

impl RbfRegressor {
    /// A regressor with kernel `exp(-gamma |x - c|²)`, `centres`, the constant term `bias` (one per
    /// output) and `weights` (row-major, `centres.len()` rows of `bias.len()`).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a gamma that is not positive and finite, no outputs, a weight
    /// count that does not match, a non-finite value; [`Error::LimitExceeded`] past
    /// [`MAX_CENTRES`] or [`MAX_OUTPUTS`].
    pub fn new(gamma: f32, centres: Vec<[f32; 3]>, bias: Vec<f32>, weights: Vec<f32>) -> Result<Self> {
        if !(gamma.is_finite() && gamma > 0.0) {
            return Err(invalid("gamma", gamma.to_string(), "a positive, finite kernel precision"));
        }
        if centres.len() > MAX_CENTRES {
            return Err(Error::LimitExceeded {
                what: "regressor centres",
                value: centres.len() as u64,
                limit: MAX_CENTRES as u64,
            });
        }
        if bias.len() > MAX_OUTPUTS {
            return Err(Error::LimitExceeded {
                what: "regressor outputs",
                value: bias.len() as u64,
                limit: MAX_OUTPUTS as u64,
            });
        }
        if bias.is_empty() {
            return Err(invalid("outputs", "0".into(), "at least one output"));
        }
        if weights.len() != centres.len() * bias.len() {
            return Err(invalid(
                "weights",
                format!("{} for {} centres x {} outputs", weights.len(), centres.len(), bias.len()),
                "one weight per centre and output",
            ));
        }
        let finite = centres.iter().flatten().chain(&bias).chain(&weights).all(|v| v.is_finite());
        if !finite {
            return Err(invalid("regressor", "a non-finite value".into(), "finite centres, bias and weights"));
        }
        Ok(Self { gamma, centres, bias, weights })
    }

    /// The kernel precision γ (1 / (2σ²) for a kernel width σ).
    pub fn gamma(&self) -> f32 {
        self.gamma
    }

    /// The relevance vectors.
    pub fn centres(&self) -> &[[f32; 3]] {
        &self.centres
    }

    /// The constant term, one per output.
    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// The weights, row-major: one row of [`Self::outputs`] values per centre.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// The number of outputs D.
    pub fn outputs(&self) -> usize {
        self.bias.len()
    }

    /// Writes the prediction at `x` into `out` (of [`Self::outputs`] values).
    ///
    /// # Errors
    /// [`Error::OutputLength`] if `out` has another length.
    pub fn predict_into(&self, x: [f32; 3], out: &mut [f32]) -> Result<()> {
        if out.len() != self.bias.len() {
            return Err(Error::OutputLength {
                what: "regressor outputs",
                expected: self.bias.len(),
                actual: out.len(),
            });
        }
        out.copy_from_slice(&self.bias);
        let d = self.bias.len();
        for (c, row) in self.centres.iter().zip(self.weights.chunks_exact(d)) {
            let r2 = (x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2) + (x[2] - c[2]).powi(2);
            let k = (-self.gamma * r2).exp();
            // Kernels this small change no output by a visible amount (weights are O(1) metres or
            // plane units); skipping them halves the work for the far side of the torus.
            if k < 1e-7 {
                continue;
            }
            for (o, w) in out.iter_mut().zip(row) {
                *o += k * w;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predicts_bias_plus_weighted_kernels() {
        let r =
            RbfRegressor::new(2.0, vec![[0.0; 3], [1.0, 0.0, 0.0]], vec![1.0, -1.0], vec![1.0, 0.0, 0.0, 2.0]).unwrap();
        let mut out = [0.0; 2];
        r.predict_into([0.0; 3], &mut out).unwrap();
        let k = (-2.0f32).exp();
        assert!((out[0] - 2.0).abs() < 1e-6);
        assert!((out[1] - (-1.0 + 2.0 * k)).abs() < 1e-6);
    }

    #[test]
    fn rejects_bad_parts_and_buffers() {
        assert!(RbfRegressor::new(0.0, vec![], vec![0.0], vec![]).is_err());
        assert!(RbfRegressor::new(f32::NAN, vec![], vec![0.0], vec![]).is_err());
        assert!(RbfRegressor::new(1.0, vec![], vec![], vec![]).is_err());
        assert!(RbfRegressor::new(1.0, vec![[0.0; 3]], vec![0.0], vec![]).is_err());
        assert!(RbfRegressor::new(1.0, vec![[f32::INFINITY, 0.0, 0.0]], vec![0.0], vec![1.0]).is_err());
        let r = RbfRegressor::new(1.0, vec![[0.0; 3]], vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
        assert!(matches!(r.predict_into([0.0; 3], &mut [0.0; 3]), Err(Error::OutputLength { .. })));
    }
}
