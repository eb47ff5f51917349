//! Scene geometry: cameras that look at a person from a viewpoint (θ, φ) and project 3D poses to the
//! image ([`camera`]); homographies from point pairs, vanishing points, the horizon and the
//! projection through a vertical plane between two views (thesis ch. 4, appendix A,
//! [`homography`]). The calibration format and tool arrive with the tracker.

pub mod camera;
pub mod homography;
