//! Tracking people over frames (thesis ch. 3-5). So far the plain mode for webcams:
//! [`by_detection`], a Kalman filter per person on the detector's boxes that gives stable ids and
//! smoothed joints. The particle filter on the pose-viewpoint torus arrives with the torus
//! regressors.

pub mod by_detection;
pub mod torus_model;
