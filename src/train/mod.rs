//! Training-only code (`--features train`, native only, never compiled to wasm): data set readers
//! and the stages that turn them into training data.
//!
//! - [`mocap`]: BVH and ASF/AMC motion capture readers, forward kinematics to our 13 joints in
//!   metres (Z up), the CMU files' quirks.
//! - [`gait`]: ground level, walking direction, right heel strikes, gait phase µ, canonical
//!   (hip-centred, facing +Y) poses, cycles resampled by phase and mean walking cycles (thesis
//!   sect. 5.4.1).
//! - [`body`], [`render`]: a posable clothed 3D body driven by those poses and its ray-cast
//!   rasteriser (RGBA, silhouette, projected joints with visibility), framed in the aligned window.
//! - [`composite`]: rendered people over real backgrounds, with photometric randomisation.
//! - [`datasets`]: the real labelled people (TUD-Pedestrians, LSP, PARSE) in our 13 joints, with
//!   their splits (whole TUD sequences held out) and the side decisions each data set needs.
//! - [`crops`]: any labelled person aligned into the 96x160 window (the rules and their counts are
//!   in its docs), the RGB crop, joints and mask, and mirroring.
//! - [`negatives`]: random background windows of INRIA's person-free photos, split by image.
//! - [`pose_fit`]: gait phase and viewpoint of real walkers from their 2D joints.
//! - [`classes`]: pose classes on the torus grid and k-means clusters of 2D poses.
//! - [`dataset`]: all of the above into one training set with a pose-set manifest; [`sheets`]: its
//!   pictures.
//! - [`llr`]: log-likelihood-ratio gradient maps of sets of classes (sect. 6.2.1), where HOG blocks
//!   discriminate.
//! - [`hierarchy`]: the bottom-up class hierarchy of algorithm 6 (sect. 6.3.1).
//! - [`svm`]: linear SVMs by dual coordinate descent (the cascades' rejectors, sect. 6.3.2) and the
//!   ROC threshold nearest (FP 0, TP 1).
//! - [`domain_gap`]: how well a linear HOG classifier tells rendered people from real ones.
//! - [`rejectors`]: rejector selection per branch (algorithm 7, sect. 6.3.2).
//! - [`cascades`]: training the ensemble of randomized cascades and measuring a model (sect. 6.3-6.5).
//! - [`baselines`], [`forest`], [`psh`]: the thesis's baselines (one-vs-all SVMs, random forest,
//!   parameter-sensitive hashing) on dense HOG grids, in the same harness (sect. 6.5).
//! - [`hard_negatives`]: mining false detections on background photos (sect. 7.2).
//! - [`scoring`]: detections and poses scored against annotations (AP@0.5, detection rate, false
//!   positives per image, PCK@0.2 of the torso, joint error), for `cascade-pose eval`.
//! - [`rng`]: the seeded generator every random choice draws from (now in the core, re-exported).

pub mod baselines;
pub mod body;
pub mod cascade_sheets;
pub mod cascades;
pub mod classes;
pub mod composite;
pub mod crops;
pub mod dataset;
pub mod datasets;
pub mod domain_gap;
pub mod forest;
pub mod gait;
pub mod hard_negatives;
pub mod hierarchy;
pub mod llr;
pub mod mocap;
pub mod negatives;
pub mod pose_fit;
pub mod psh;
pub mod rejectors;
pub mod render;
pub mod rvm;
pub mod scoring;
pub mod sheets;
pub mod svm;
pub mod torus_regressors;
pub mod verifier;
pub mod walk_scenes;

pub use crate::rng;
