//! Tracking people over frames (thesis ch. 3-5):
//! - [`particle`]: the calibrated particle filter of ch. 5 over ground position and the
//!   pose-viewpoint torus, matching the silhouettes of the [`torus_model`] with the image
//!   [`evidence`] (edges and background subtraction);
//! - [`by_detection`]: the plain mode for webcams, a Kalman filter per person on the detector's
//!   boxes that gives stable ids and smoothed joints.

pub mod by_detection;
pub mod evidence;
pub mod particle;
pub mod torus_model;
