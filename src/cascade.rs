//! The ensemble of randomized hierarchical cascades of thesis ch. 6 at run time: the class tree,
//! each branch's ranked pool of HOG-block rejectors, and voting over the pose classes
//! (sect. 6.3.3, eqs. 6.12-6.19).
//!
//! - The **tree** has the leaf classes as nodes `0..classes` and the root as the last node; every
//!   other node is a branch of exactly one parent, so a branch is named by its child node.
//! - Each branch `b` holds a pool `B_b` of rejectors ranked best first (sect. 6.3.2): a HOG block
//!   at (x, y) of the 96x160 window with a shape from Ψ, a linear projection `f(h) = w·h` and a
//!   cut; the rejector lets the window down the branch iff `f(h) >= cut` (the thesis writes this
//!   `p·f(h) < p·τ` with a parity; the training code folds the parity and the SVM's bias into the
//!   cut).
//! - A **cascade** `r_k` picks one rejector per branch, `Φ_k(b)` (eq. 6.13). Classifying a window
//!   with it explores *every* branch whose chosen rejector accepts, from the root down, so one
//!   cascade can vote for several classes or for none (eq. 6.17); the votes of `n_c` cascades add
//!   up to `O_ω ∈ [0, n_c]` (eqs. 6.18-6.19).
//! - An [`Ensemble`] is a stored list of Φ vectors; [`Ensemble::draw`] makes one from a seed, and
//!   [`Cascades::classify_random`] draws Φ on line, branch by branch as the search reaches them, for
//!   the on-line randomization of the detector (thesis eq. 7.3).
//!
//! Each rejector's decision is computed at most once per window: a second cascade choosing the
//! same rejector reads the memo in [`Scratch`], which is what makes hundreds of cascades cheap.

use crate::error::{Error, Result};
use crate::gradient::Binning;
use crate::hog::{BlockShape, IntegralHistogram};
use crate::rng::Rng;
use crate::skeleton::{Pose2d, JOINT_COUNT};
use crate::verify::Verifier;
use crate::window::{WINDOW_HEIGHT_PX, WINDOW_WIDTH_PX};

/// The most pose classes a model may have.
pub const MAX_CLASSES: usize = 1024;
/// The most tree nodes (leaves, inner nodes and the root).
pub const MAX_NODES: usize = 2 * MAX_CLASSES;
/// The most rejectors over all branches.
pub const MAX_REJECTORS: usize = 1 << 18;
/// The most rejectors in one branch's pool (a Φ entry is a `u16`).
pub const MAX_POOL: usize = u16::MAX as usize;
/// The most cascades in a stored ensemble.
pub const MAX_CASCADES: usize = 4096;
/// The most weights over all rejectors.
pub const MAX_WEIGHTS: usize = 1 << 24;

/// A 3D joint position in metres (Z up, the person facing +Y at θ = 0; see [`crate::geometry`]).
pub type Pose3d = [[f32; 3]; JOINT_COUNT];

/// What a class stands for: its place on the torus and its mean poses.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassInfo {
    /// Gait phase µ of the class centre, in [0, 1).
    pub mu: f32,
    /// Viewpoint θ of the class centre, radians.
    pub theta_rad: f32,
    /// Mean 2D pose of the class's training crops, in window pixels (96x160).
    pub pose_2d: Pose2d,
    /// Mean 3D pose, metres, body-centred.
    pub pose_3d: Pose3d,
}

/// One weak classifier: a HOG block and a linear cut on its descriptor.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejector {
    /// Block top-left corner in window pixels.
    pub x: usize,
    /// Block top-left corner in window pixels.
    pub y: usize,
    /// Block size and cells.
    pub shape: BlockShape,
    /// Projection `w` (length `shape.descriptor_len(bins)`).
    pub weights: Vec<f32>,
    /// Accept iff `w·h >= cut`.
    pub cut: f32,
}

/// The class tree: `nodes[i]` lists node i's children (empty for leaves `0..classes`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tree {
    /// Children of each node; the last node is the root.
    pub children: Vec<Vec<usize>>,
}

/// A validated model: tree, rejector pools, class descriptions and a stored ensemble.
#[derive(Debug, Clone, PartialEq)]
pub struct Cascades {
    binning: Binning,
    /// The histogram grid its blocks lie on, in pixels ([`IntegralHistogram::with_grid`]).
    hist_grid_px: usize,
    grid: (usize, usize),
    classes: Vec<ClassInfo>,
    tree: Tree,
    /// Ranked pool of each node's branch (empty for the root).
    pools: Vec<Vec<Rejector>>,
    /// Index of each node's first rejector in the flat memo.
    pool_start: Vec<usize>,
    rejector_count: usize,
    max_descriptor: usize,
    ensemble: Ensemble,
    /// The window verifier the detector re-scores proposals with, if the model has one.
    verifier: Option<Verifier>,
}

/// A list of cascades: `Φ_k(b)` for every cascade k and node b (entry of the root unused).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ensemble {
    nodes: usize,
    phi: Vec<u16>,
}

impl Ensemble {
    /// `count` cascades for a tree whose node `b` has a pool of `pools[b]` rejectors, each Φ entry
    /// uniform over the first `min(pools[b], limit)` of them (the `n_h` best), drawn from `rng`.
    pub fn draw(pools: &[usize], count: usize, limit: usize, rng: &mut Rng) -> Self {
        let mut phi = Vec::with_capacity(count * pools.len());
        for _ in 0..count {
            for &n in pools {
                phi.push(rng.below(n.min(limit).min(MAX_POOL) as u32) as u16);
            }
        }
        Self { nodes: pools.len(), phi }
    }

    /// An ensemble from stored Φ vectors, `nodes` entries per cascade.
    ///
    /// # Errors
    /// [`Error::Malformed`] if the entries are not whole cascades.
    pub fn from_phi(nodes: usize, phi: Vec<u16>) -> Result<Self> {
        if nodes == 0 || phi.len() % nodes != 0 {
            return Err(Error::Malformed {
                reason: format!("{} cascade entries are not a whole number of cascades of {nodes} nodes", phi.len()),
            });
        }
        Ok(Self { nodes, phi })
    }

    /// Number of cascades.
    pub fn len(&self) -> usize {
        self.phi.len().checked_div(self.nodes).unwrap_or(0)
    }

    /// Whether there is no cascade.
    pub fn is_empty(&self) -> bool {
        self.phi.is_empty()
    }

    /// Nodes per cascade.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// The Φ entries, cascade after cascade.
    pub fn phi(&self) -> &[u16] {
        &self.phi
    }

    /// The first `count` cascades (all of them if there are fewer).
    pub fn truncated(&self, count: usize) -> Self {
        Self { nodes: self.nodes, phi: self.phi[..count.min(self.len()) * self.nodes].to_vec() }
    }
}

/// Reusable buffers for [`Cascades::classify`]: after the first call on a model, classifying
/// allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    votes: Vec<u32>,
    memo_generation: Vec<u32>,
    memo_accept: Vec<bool>,
    generation: u32,
    descriptor: Vec<f32>,
    stack: Vec<usize>,
    /// Rejector evaluations (block descriptors computed) in the last call.
    pub evaluated: usize,
}

impl Scratch {
    /// The votes of the last classification, one per class.
    pub fn votes(&self) -> &[u32] {
        &self.votes
    }
}

/// Where a cascade's Φ entries come from.
enum Choice<'a> {
    Stored(&'a Ensemble, usize),
    /// Generator, pool limit, cascade count.
    Drawn(&'a mut Rng, usize, usize),
}

impl Cascades {
    /// Assembles and validates a model.
    ///
    /// # Errors
    /// [`Error::Malformed`] if the tree is not a tree over `classes.len()` leaves with the root
    /// last, a leaf is missing, an inner node has fewer than 2 children, a pool is empty (except the
    /// root's) or holds a block outside the window or with the wrong descriptor length, a weight or
    /// cut is not finite, or the ensemble does not fit the pools; [`Error::LimitExceeded`] beyond
    /// the limits above.
    pub fn new(
        binning: Binning,
        grid: (usize, usize),
        classes: Vec<ClassInfo>,
        tree: Tree,
        pools: Vec<Vec<Rejector>>,
        ensemble: Ensemble,
    ) -> Result<Self> {
        let malformed = |reason: String| Error::Malformed { reason };
        let n = classes.len();
        let limit = |what: &'static str, value: usize, limit: usize| {
            if value > limit {
                Err(Error::LimitExceeded { what, value: value as u64, limit: limit as u64 })
            } else {
                Ok(())
            }
        };
        limit("classes", n, MAX_CLASSES)?;
        limit("tree nodes", tree.children.len(), MAX_NODES)?;
        if n == 0 {
            return Err(malformed("a model needs at least one class".into()));
        }
        if grid.0 * grid.1 != n && grid != (0, 0) {
            return Err(malformed(format!("a {}x{} torus grid does not have {n} classes", grid.0, grid.1)));
        }
        let nodes = tree.children.len();
        if nodes < n || (n > 1 && nodes == n) {
            return Err(malformed(format!("{nodes} tree nodes cannot hold {n} leaves and a root")));
        }
        let root = nodes - 1;
        let mut parent = vec![usize::MAX; nodes];
        for (p, kids) in tree.children.iter().enumerate() {
            if p < n && !kids.is_empty() {
                return Err(malformed(format!("leaf {p} has children")));
            }
            if p >= n && kids.len() < 2 {
                return Err(malformed(format!("inner node {p} has {} children, needs at least 2", kids.len())));
            }
            for &c in kids {
                // Children come before their parent, so the tree has no cycles.
                if c >= p {
                    return Err(malformed(format!("node {p} lists child {c}, which is not an earlier node")));
                }
                if parent[c] != usize::MAX {
                    return Err(malformed(format!("node {c} has two parents ({} and {p})", parent[c])));
                }
                parent[c] = p;
            }
        }
        if let Some(orphan) = (0..root).find(|&i| parent[i] == usize::MAX) {
            return Err(malformed(format!("node {orphan} is not reachable from the root")));
        }
        if pools.len() != nodes {
            return Err(malformed(format!("{} rejector pools for {nodes} nodes", pools.len())));
        }
        let bins = binning.bins();
        let mut pool_start = Vec::with_capacity(nodes);
        let mut total = 0usize;
        let mut weights = 0usize;
        let mut max_descriptor = 0;
        for (b, pool) in pools.iter().enumerate() {
            pool_start.push(total);
            if b == root && !pool.is_empty() {
                return Err(malformed("the root is no branch and has no rejectors".into()));
            }
            if b != root && pool.is_empty() {
                return Err(malformed(format!("branch {b} has no rejector")));
            }
            limit("rejectors in a pool", pool.len(), MAX_POOL)?;
            total += pool.len();
            limit("rejectors", total, MAX_REJECTORS)?;
            for (i, r) in pool.iter().enumerate() {
                let len = r.shape.descriptor_len(bins);
                if r.x + r.shape.width_px() > WINDOW_WIDTH_PX || r.y + r.shape.height_px() > WINDOW_HEIGHT_PX {
                    return Err(malformed(format!(
                        "rejector {i} of branch {b}: a {}x{} block at ({}, {}) leaves the 96x160 window",
                        r.shape.width_px(),
                        r.shape.height_px(),
                        r.x,
                        r.y
                    )));
                }
                if r.weights.len() != len {
                    return Err(malformed(format!(
                        "rejector {i} of branch {b} has {} weights, its block needs {len}",
                        r.weights.len()
                    )));
                }
                if !r.cut.is_finite() || r.weights.iter().any(|w| !w.is_finite()) {
                    return Err(malformed(format!(
                        "rejector {i} of branch {b} has a weight or cut that is not finite"
                    )));
                }
                weights += len;
                limit("rejector weights", weights, MAX_WEIGHTS)?;
                max_descriptor = max_descriptor.max(len);
            }
        }
        if classes.iter().any(|c| {
            !c.mu.is_finite()
                || !c.theta_rad.is_finite()
                || c.pose_2d.iter().flatten().any(|v| !v.is_finite())
                || c.pose_3d.iter().flatten().any(|v| !v.is_finite())
        }) {
            return Err(malformed("a class description has a value that is not finite".into()));
        }
        let model = Self {
            binning,
            hist_grid_px: 1,
            grid,
            classes,
            tree,
            pools,
            pool_start,
            rejector_count: total,
            max_descriptor,
            ensemble: Ensemble { nodes, phi: Vec::new() },
            verifier: None,
        };
        model.check_ensemble(&ensemble)?;
        Ok(Self { ensemble, ..model })
    }

    /// The same model read from histograms on a grid of `grid_px` pixels (1 by default: every
    /// pixel corner), which every rejector's block must lie on (corner and cells at multiples of
    /// `grid_px`, [`BlockShape::on_grid`]).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a grid outside 1..=16, [`Error::Malformed`] naming the first
    /// rejector off the grid.
    pub fn with_hist_grid(self, grid_px: usize) -> Result<Self> {
        IntegralHistogram::with_grid(self.binning, grid_px)?;
        for (b, pool) in self.pools.iter().enumerate() {
            if let Some(i) =
                pool.iter().position(|r| r.x % grid_px != 0 || r.y % grid_px != 0 || !r.shape.on_grid(grid_px))
            {
                let r = &pool[i];
                return Err(Error::Malformed {
                    reason: format!(
                        "rejector {i} of branch {b}: a {}x{} block of {} cells at ({}, {}) is off the {grid_px} px grid",
                        r.shape.width_px(),
                        r.shape.height_px(),
                        r.shape.cells(),
                        r.x,
                        r.y
                    ),
                });
            }
        }
        if self.verifier.is_some() && crate::verify::BLOCK_STRIDE_PX % grid_px != 0 {
            return Err(Error::Malformed {
                reason: format!("the window verifier's 8 px blocks are off the {grid_px} px grid"),
            });
        }
        Ok(Self { hist_grid_px: grid_px, ..self })
    }

    /// The model with a window verifier ([`crate::verify`]) that reads its histograms.
    ///
    /// # Errors
    /// [`Error::Malformed`] if the verifier has another bin count, or its blocks are off the
    /// model's histogram grid.
    pub fn with_verifier(self, verifier: Verifier) -> Result<Self> {
        if verifier.bins() != self.binning.bins() {
            return Err(Error::Malformed {
                reason: format!(
                    "the window verifier reads {} bins, the cascades {}",
                    verifier.bins(),
                    self.binning.bins()
                ),
            });
        }
        let grid = self.hist_grid_px;
        Self { verifier: Some(verifier), ..self }.with_hist_grid(grid)
    }

    /// The model without its window verifier.
    pub fn without_verifier(self) -> Self {
        Self { verifier: None, ..self }
    }

    /// The window verifier, if the model has one.
    pub fn verifier(&self) -> Option<&Verifier> {
        self.verifier.as_ref()
    }

    /// The histogram grid the model reads, in pixels.
    pub fn hist_grid_px(&self) -> usize {
        self.hist_grid_px
    }

    /// An empty integral histogram of the binning and grid this model reads.
    pub fn histogram(&self) -> IntegralHistogram {
        // The grid was validated by `with_hist_grid`.
        IntegralHistogram::with_grid(self.binning, self.hist_grid_px)
            .unwrap_or_else(|_| IntegralHistogram::new(self.binning))
    }

    fn same_tree(&self, ensemble: &Ensemble) -> Result<()> {
        if ensemble.nodes != self.pools.len() {
            return Err(Error::Malformed {
                reason: format!("an ensemble of {} nodes for a tree of {}", ensemble.nodes, self.pools.len()),
            });
        }
        Ok(())
    }

    fn check_ensemble(&self, ensemble: &Ensemble) -> Result<()> {
        if ensemble.len() > MAX_CASCADES {
            return Err(Error::LimitExceeded {
                what: "cascades",
                value: ensemble.len() as u64,
                limit: MAX_CASCADES as u64,
            });
        }
        self.same_tree(ensemble)?;
        for k in 0..ensemble.len() {
            for (b, &phi) in ensemble.phi[k * ensemble.nodes..][..ensemble.nodes].iter().enumerate() {
                if usize::from(phi) >= self.pools[b].len().max(1) {
                    return Err(Error::Malformed {
                        reason: format!(
                            "cascade {k} picks rejector {phi} of branch {b}, which has {}",
                            self.pools[b].len()
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// Replaces the stored ensemble.
    ///
    /// # Errors
    /// As [`Cascades::new`] for an ensemble that does not fit; the model is then unchanged.
    pub fn set_ensemble(&mut self, ensemble: Ensemble) -> Result<()> {
        self.check_ensemble(&ensemble)?;
        self.ensemble = ensemble;
        Ok(())
    }

    /// The orientation binning the rejectors' HOG blocks use.
    pub fn binning(&self) -> &Binning {
        &self.binning
    }

    /// The torus grid (views, phases) of the classes, or (0, 0) for classes that are not a grid.
    pub fn grid(&self) -> (usize, usize) {
        self.grid
    }

    /// The classes.
    pub fn classes(&self) -> &[ClassInfo] {
        &self.classes
    }

    /// The class tree.
    pub fn tree(&self) -> &Tree {
        &self.tree
    }

    /// The root node.
    pub fn root(&self) -> usize {
        self.tree.children.len() - 1
    }

    /// Each node's rejector pool, best first (the root's is empty).
    pub fn pools(&self) -> &[Vec<Rejector>] {
        &self.pools
    }

    /// Pool sizes per node.
    pub fn pool_sizes(&self) -> Vec<usize> {
        self.pools.iter().map(Vec::len).collect()
    }

    /// Rejectors over all branches.
    pub fn rejector_count(&self) -> usize {
        self.rejector_count
    }

    /// The stored ensemble.
    pub fn ensemble(&self) -> &Ensemble {
        &self.ensemble
    }

    /// Sizes the buffers of `scratch` for this model (done by the classify calls too).
    pub fn prepare(&self, scratch: &mut Scratch) {
        scratch.votes.resize(self.classes.len(), 0);
        if scratch.memo_generation.len() != self.rejector_count {
            scratch.memo_generation.clear();
            scratch.memo_generation.resize(self.rejector_count, 0);
            scratch.memo_accept.clear();
            scratch.memo_accept.resize(self.rejector_count, false);
            scratch.generation = 0;
        }
        scratch.descriptor.resize(self.max_descriptor, 0.0);
        if scratch.stack.capacity() < self.tree.children.len() {
            scratch.stack.reserve(self.tree.children.len());
        }
    }

    /// Votes of the first `count` stored cascades for the 96x160 window whose top-left corner is
    /// at (x, y) of `hist`'s image, left in `scratch.votes()` (and returned).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] if `hist` uses another binning; [`Error::BlockOutside`] if the
    /// window leaves its image.
    pub fn classify<'s>(
        &self,
        hist: &IntegralHistogram,
        x: usize,
        y: usize,
        count: usize,
        scratch: &'s mut Scratch,
    ) -> Result<&'s [u32]> {
        self.run(hist, x, y, Choice::Stored(&self.ensemble, count), None, scratch)
    }

    /// As [`Cascades::classify`] with cascades of another ensemble (one made for this model).
    ///
    /// # Errors
    /// As [`Cascades::classify`], and [`Error::Malformed`] for an ensemble of another tree.
    pub fn classify_with<'s>(
        &self,
        ensemble: &Ensemble,
        hist: &IntegralHistogram,
        x: usize,
        y: usize,
        count: usize,
        scratch: &'s mut Scratch,
    ) -> Result<&'s [u32]> {
        self.same_tree(ensemble)?;
        self.run(hist, x, y, Choice::Stored(ensemble, count), None, scratch)
    }

    /// Adds the votes of cascades `from..to` of `ensemble` to those of the previous call on the
    /// same window and ensemble (the memo of rejector decisions carries over): classify with a few
    /// cascades, look at the votes, then continue with more (the adaptive cascade filtering of
    /// thesis eq. 7.4). The caller keeps the window and ensemble the same; with another window the
    /// memo would be stale.
    ///
    /// # Errors
    /// As [`Cascades::classify_with`].
    pub fn classify_more<'s>(
        &self,
        ensemble: &Ensemble,
        hist: &IntegralHistogram,
        (x, y): (usize, usize),
        cascades: std::ops::Range<usize>,
        scratch: &'s mut Scratch,
    ) -> Result<&'s [u32]> {
        self.same_tree(ensemble)?;
        self.run(hist, x, y, Choice::Stored(ensemble, cascades.end), Some(cascades.start), scratch)
    }

    /// Votes of `count` cascades drawn on line from `rng` for the window at `(x, y)` (each Φ entry
    /// uniform over the branch's first `limit` rejectors, drawn when the search reaches the
    /// branch).
    ///
    /// # Errors
    /// As [`Cascades::classify`].
    pub fn classify_random<'s>(
        &self,
        hist: &IntegralHistogram,
        (x, y): (usize, usize),
        count: usize,
        limit: usize,
        rng: &mut Rng,
        scratch: &'s mut Scratch,
    ) -> Result<&'s [u32]> {
        self.run(hist, x, y, Choice::Drawn(rng, limit.max(1), count), None, scratch)
    }

    /// Runs cascades `0..count` afresh (votes and memo cleared), or with `more = Some(from)`
    /// cascades `from..count` on top of the previous call's votes and memo.
    fn run<'s>(
        &self,
        hist: &IntegralHistogram,
        x: usize,
        y: usize,
        mut choice: Choice<'_>,
        more: Option<usize>,
        scratch: &'s mut Scratch,
    ) -> Result<&'s [u32]> {
        if hist.binning() != &self.binning {
            return Err(Error::InvalidOption {
                name: "binning",
                value: format!("{} bins, signed {}", hist.binning().bins(), hist.binning().signed()),
                expected: "the binning the model was trained with",
            });
        }
        if hist.grid() != self.hist_grid_px {
            return Err(Error::InvalidOption {
                name: "histogram grid",
                value: format!("{} px", hist.grid()),
                expected: "the grid the model reads (Cascades::histogram)",
            });
        }
        if x + WINDOW_WIDTH_PX > hist.width() || y + WINDOW_HEIGHT_PX > hist.height() {
            return Err(Error::BlockOutside {
                x,
                y,
                width: WINDOW_WIDTH_PX,
                height: WINDOW_HEIGHT_PX,
                image_width: hist.width(),
                image_height: hist.height(),
            });
        }
        let fresh = more.is_none() || scratch.votes.len() != self.classes.len() || scratch.generation == 0;
        self.prepare(scratch);
        if fresh {
            scratch.votes.fill(0);
            scratch.evaluated = 0;
            scratch.generation = scratch.generation.wrapping_add(1);
            if scratch.generation == 0 {
                scratch.memo_generation.fill(0);
                scratch.generation = 1;
            }
        }
        let from = if fresh { 0 } else { more.unwrap_or(0) };
        let count = match &choice {
            Choice::Stored(e, count) => (*count).min(e.len()),
            Choice::Drawn(_, _, count) => *count,
        };
        let root = self.root();
        if root < self.classes.len() {
            // A one-class model: every cascade votes for it.
            scratch.votes[0] = u32::try_from(count).unwrap_or(u32::MAX);
            return Ok(&scratch.votes);
        }
        for k in from..count {
            scratch.stack.clear();
            scratch.stack.push(root);
            while let Some(node) = scratch.stack.pop() {
                for &child in &self.tree.children[node] {
                    let pick = match &mut choice {
                        Choice::Stored(e, _) => usize::from(e.phi[k * e.nodes + child]),
                        Choice::Drawn(rng, limit, _) => rng.below(self.pools[child].len().min(*limit) as u32) as usize,
                    };
                    if self.accepts(hist, x, y, child, pick, scratch)? {
                        if child < self.classes.len() {
                            scratch.votes[child] += 1;
                        } else {
                            scratch.stack.push(child);
                        }
                    }
                }
            }
        }
        Ok(&scratch.votes)
    }

    fn accepts(
        &self,
        hist: &IntegralHistogram,
        x: usize,
        y: usize,
        branch: usize,
        pick: usize,
        scratch: &mut Scratch,
    ) -> Result<bool> {
        let id = self.pool_start[branch] + pick;
        if scratch.memo_generation[id] == scratch.generation {
            return Ok(scratch.memo_accept[id]);
        }
        let r = &self.pools[branch][pick];
        let h = &mut scratch.descriptor[..r.weights.len()];
        let accept = hist.block_dot(x + r.x, y + r.y, &r.shape, &r.weights, h)? >= r.cut;
        scratch.memo_generation[id] = scratch.generation;
        scratch.memo_accept[id] = accept;
        scratch.evaluated += 1;
        Ok(accept)
    }

    /// The vote-weighted mean of the classes' mean 2D poses (thesis sect. 7.3), in window pixels;
    /// `None` when no class has a vote.
    pub fn mean_pose_2d(&self, votes: &[u32]) -> Option<Pose2d> {
        mean_pose_2d(&self.classes, votes)
    }

    /// The vote-weighted mean of the classes' mean 3D poses; `None` when no class has a vote.
    pub fn mean_pose_3d(&self, votes: &[u32]) -> Option<Pose3d> {
        weighted_mean(self.classes.iter().map(|c| &c.pose_3d), votes)
    }
}

/// The mean of `poses` weighted by `votes`; `None` when no vote is cast.
fn weighted_mean<'a, const D: usize>(
    poses: impl Iterator<Item = &'a [[f32; D]; JOINT_COUNT]>,
    votes: &[u32],
) -> Option<[[f32; D]; JOINT_COUNT]> {
    let total: u64 = votes.iter().map(|&v| u64::from(v)).sum();
    if total == 0 {
        return None;
    }
    let mut out = [[0.0f32; D]; JOINT_COUNT];
    for (pose, &v) in poses.zip(votes) {
        let w = v as f32 / total as f32;
        for (o, p) in out.iter_mut().zip(pose) {
            for (o, p) in o.iter_mut().zip(p) {
                *o += w * p;
            }
        }
    }
    Some(out)
}

/// The vote-weighted mean of `classes`' mean 2D poses; `None` when no class has a vote.
pub fn mean_pose_2d(classes: &[ClassInfo], votes: &[u32]) -> Option<Pose2d> {
    weighted_mean(classes.iter().map(|c| &c.pose_2d), votes)
}

/// Per joint, the vote-weighted standard deviation of `classes`' mean 2D positions around their
/// weighted mean, in window pixels: how much the voted classes disagree about where the joint is
/// (0 when all votes agree). `None` when no class has a vote.
pub fn joint_spread(classes: &[ClassInfo], votes: &[u32]) -> Option<[f32; JOINT_COUNT]> {
    let mean = mean_pose_2d(classes, votes)?;
    let total: u64 = votes.iter().map(|&v| u64::from(v)).sum();
    let mut var = [0.0f32; JOINT_COUNT];
    for (c, &v) in classes.iter().zip(votes) {
        let w = v as f32 / total as f32;
        for ((s, p), m) in var.iter_mut().zip(&c.pose_2d).zip(&mean) {
            *s += w * ((p[0] - m[0]).powi(2) + (p[1] - m[1]).powi(2));
        }
    }
    Some(var.map(f32::sqrt))
}

/// The class with the most votes (the lowest index among ties); `None` when no class has a vote.
pub fn best_class(votes: &[u32]) -> Option<usize> {
    let (best, &v) = votes.iter().enumerate().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))?;
    (v > 0).then_some(best)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::gradient::BinningOptions;
    use crate::hog::{BlockAspect, BlockShapeOptions};
    use crate::image::GrayImage;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    fn binning() -> Binning {
        Binning::from_options(&BinningOptions::default()).unwrap()
    }

    fn shape() -> BlockShape {
        BlockShape::from_options(&BlockShapeOptions { width_px: 16, cells: 2, aspect: BlockAspect::Square }).unwrap()
    }

    /// A rejector that accepts everything (`cut` below 0) or nothing (`cut` above 0): zero weights.
    fn constant(accept: bool) -> Rejector {
        Rejector { x: 8, y: 8, shape: shape(), weights: vec![0.0; 36], cut: if accept { -1.0 } else { 1.0 } }
    }

    /// A rejector that accepts a block with mostly horizontal (`bin` 0) or vertical (`bin` 4..5)
    /// gradients at (40, 72).
    fn oriented(bins: &[usize]) -> Rejector {
        let mut weights = vec![0.0; 36];
        for cell in 0..4 {
            for &b in bins {
                weights[cell * 9 + b] = 1.0;
            }
        }
        Rejector { x: 40, y: 72, shape: shape(), weights, cut: 0.6 }
    }

    fn info(k: usize) -> ClassInfo {
        ClassInfo {
            mu: 0.25 * k as f32,
            theta_rad: 0.0,
            pose_2d: [[10.0 * k as f32, 100.0]; JOINT_COUNT],
            pose_3d: [[0.0, 0.0, k as f32]; JOINT_COUNT],
        }
    }

    /// Classes 0, 1, 2; node 3 = {0, 1}; root 4 = {3, 2}. Pools: node 3 accepts, class 2 rejects,
    /// class 0 accepts, class 1 has [accept, reject].
    pub(crate) fn toy() -> Cascades {
        let tree = Tree { children: vec![vec![], vec![], vec![], vec![0, 1], vec![3, 2]] };
        let pools = vec![
            vec![constant(true)],
            vec![constant(true), constant(false)],
            vec![constant(false)],
            vec![constant(true)],
            vec![],
        ];
        let ensemble = Ensemble::from_phi(5, vec![0, 0, 0, 0, 0, 0, 1, 0, 0, 0]).unwrap();
        Cascades::new(binning(), (0, 0), (0..3).map(info).collect(), tree, pools, ensemble).unwrap()
    }

    fn histogram(img: &GrayImage) -> IntegralHistogram {
        let mut h = IntegralHistogram::new(binning());
        h.compute(img);
        h
    }

    fn flat(w: usize, h: usize) -> GrayImage {
        GrayImage::from_vec(w, h, vec![128; w * h]).unwrap()
    }

    #[test]
    fn a_cascade_explores_every_accepting_branch_and_may_vote_twice() {
        let m = toy();
        let hist = histogram(&flat(96, 160));
        let mut s = Scratch::default();
        // Cascade 0 picks "accept" for class 1: votes for 0 and 1. Cascade 1 picks "reject".
        assert_eq!(m.classify(&hist, 0, 0, 1, &mut s).unwrap(), &[1, 1, 0]);
        assert_eq!(m.classify(&hist, 0, 0, 2, &mut s).unwrap(), &[2, 1, 0]);
        // Asking for more cascades than are stored uses them all.
        assert_eq!(m.classify(&hist, 0, 0, 50, &mut s).unwrap(), &[2, 1, 0]);
        // Each distinct rejector is evaluated once per window: 5 of the 6 exist in the two cascades.
        assert_eq!(s.evaluated, 5);
        assert_eq!(m.classify(&hist, 0, 0, 0, &mut s).unwrap(), &[0, 0, 0]);
        assert_eq!(best_class(&[2, 1, 0]), Some(0));
        assert_eq!(best_class(&[0, 3, 3]), Some(1));
        assert_eq!(best_class(&[0, 0, 0]), None);
    }

    #[test]
    fn mean_poses_are_vote_weighted() {
        let m = toy();
        let p = m.mean_pose_2d(&[2, 1, 1]).unwrap();
        assert!((p[0][0] - (0.0 * 2.0 + 10.0 + 20.0) / 4.0).abs() < 1e-5);
        assert_eq!(p[5][1], 100.0);
        assert!((m.mean_pose_3d(&[0, 1, 1]).unwrap()[3][2] - 1.5).abs() < 1e-6);
        assert!(m.mean_pose_2d(&[0, 0, 0]).is_none());
        // Classes 0 and 1 put every joint 10 px apart: equal votes spread them by 5 px.
        let spread = joint_spread(m.classes(), &[1, 1, 0]).unwrap();
        assert!(spread.iter().all(|&s| (s - 5.0).abs() < 1e-4), "{spread:?}");
        assert_eq!(joint_spread(m.classes(), &[3, 0, 0]).unwrap(), [0.0; JOINT_COUNT]);
        assert!(joint_spread(m.classes(), &[0, 0, 0]).is_none());
    }

    #[test]
    fn rejectors_read_the_window_at_its_offset() {
        // Vertical stripes (horizontal gradients, bin 0) inside the 16x16 block of the window at
        // (30, 20); flat elsewhere.
        let (w, h) = (200, 220);
        let mut px = vec![128u8; w * h];
        for y in 20 + 72..20 + 72 + 16 {
            for x in 30 + 40..30 + 40 + 16 {
                px[y * w + x] = if (x / 2) % 2 == 0 { 20 } else { 230 };
            }
        }
        let img = GrayImage::from_vec(w, h, px).unwrap();
        let tree = Tree { children: vec![vec![], vec![], vec![0, 1]] };
        let pools = vec![vec![oriented(&[0, 8])], vec![oriented(&[4])], vec![]];
        let ens = Ensemble::from_phi(3, vec![0, 0, 0]).unwrap();
        let m = Cascades::new(binning(), (0, 0), (0..2).map(info).collect(), tree, pools, ens).unwrap();
        let hist = histogram(&img);
        let mut s = Scratch::default();
        assert_eq!(m.classify(&hist, 30, 20, 1, &mut s).unwrap(), &[1, 0]);
        // Elsewhere the block is flat: neither accepts.
        assert_eq!(m.classify(&hist, 100, 40, 1, &mut s).unwrap(), &[0, 0]);
        // A window that leaves the image is an error, as is another binning.
        assert!(matches!(m.classify(&hist, 105, 0, 1, &mut s), Err(Error::BlockOutside { .. })));
        let mut other =
            IntegralHistogram::new(Binning::from_options(&BinningOptions { bins: 8, signed: false }).unwrap());
        other.compute(&img);
        assert!(matches!(m.classify(&other, 0, 0, 1, &mut s), Err(Error::InvalidOption { name: "binning", .. })));
    }

    #[test]
    fn drawn_cascades_are_reproducible_for_a_seed() {
        let m = toy();
        let hist = histogram(&flat(96, 160));
        let mut s = Scratch::default();
        let a = m.classify_random(&hist, (0, 0), 200, 10, &mut Rng::new(3), &mut s).unwrap().to_vec();
        let b = m.classify_random(&hist, (0, 0), 200, 10, &mut Rng::new(3), &mut s).unwrap().to_vec();
        assert_eq!(a, b);
        // Class 0 is always voted for, class 1 about half the time, class 2 never.
        assert_eq!(a[0], 200);
        assert!((70..130).contains(&a[1]), "{a:?}");
        assert_eq!(a[2], 0);
        // A pool limit of 1 only ever picks the best rejector.
        assert_eq!(m.classify_random(&hist, (0, 0), 50, 1, &mut Rng::new(3), &mut s).unwrap(), &[50, 50, 0]);
        let e1 = Ensemble::draw(&m.pool_sizes(), 40, 2, &mut Rng::new(9));
        let e2 = Ensemble::draw(&m.pool_sizes(), 40, 2, &mut Rng::new(9));
        assert_eq!(e1, e2);
        assert_eq!((e1.len(), e1.nodes()), (40, 5));
        assert_eq!(e1.truncated(3).len(), 3);
        assert_eq!(m.classify_with(&e1, &hist, 0, 0, 40, &mut s).unwrap()[0], 40);
        // Continuing in steps adds up to the same votes as one call, with no rejector evaluated
        // twice.
        let whole = m.classify_with(&e1, &hist, 0, 0, 40, &mut s).unwrap().to_vec();
        let evaluated = s.evaluated;
        m.classify_with(&e1, &hist, 0, 0, 7, &mut s).unwrap();
        m.classify_more(&e1, &hist, (0, 0), 7..25, &mut s).unwrap();
        assert_eq!(m.classify_more(&e1, &hist, (0, 0), 25..40, &mut s).unwrap(), &whole[..]);
        assert_eq!(s.evaluated, evaluated);
    }

    #[test]
    fn bad_trees_pools_and_ensembles_are_named_errors() {
        let good = toy();
        let parts = |children: Vec<Vec<usize>>, pools: Vec<Vec<Rejector>>, phi: Vec<u16>| {
            let nodes = children.len();
            Cascades::new(
                binning(),
                (0, 0),
                (0..3).map(info).collect(),
                Tree { children },
                pools,
                Ensemble::from_phi(nodes, phi).unwrap(),
            )
        };
        let pools = || good.pools().to_vec();
        let malformed = |r: Result<Cascades>| matches!(r, Err(Error::Malformed { .. }));
        // A child listed twice, a child after its parent, a leaf with children, an orphan.
        assert!(malformed(parts(vec![vec![], vec![], vec![], vec![0, 1], vec![3, 1]], pools(), vec![0; 5])));
        assert!(malformed(parts(vec![vec![], vec![], vec![], vec![0, 4], vec![3, 2]], pools(), vec![0; 5])));
        assert!(malformed(parts(vec![vec![1], vec![], vec![], vec![0, 1], vec![3, 2]], pools(), vec![0; 5])));
        assert!(malformed(parts(vec![vec![], vec![], vec![], vec![0, 1], vec![3]], pools(), vec![0; 5])));
        // An empty pool, a pool at the root, a block outside the window, wrong weights, NaN cut.
        let mut p = pools();
        p[2].clear();
        assert!(malformed(parts(good.tree().children.clone(), p, vec![0; 5])));
        let mut p = pools();
        p[4].push(constant(true));
        assert!(malformed(parts(good.tree().children.clone(), p, vec![0; 5])));
        for bad in [
            Rejector { x: 81, ..constant(true) },
            Rejector { weights: vec![0.0; 35], ..constant(true) },
            Rejector { cut: f32::NAN, ..constant(true) },
            Rejector { weights: vec![f32::INFINITY; 36], ..constant(true) },
        ] {
            let mut p = pools();
            p[0][0] = bad;
            assert!(malformed(parts(good.tree().children.clone(), p, vec![0; 5])));
        }
        // A Φ entry past its pool.
        assert!(malformed(parts(good.tree().children.clone(), pools(), vec![0, 2, 0, 0, 0])));
        assert!(Ensemble::from_phi(5, vec![0; 7]).is_err());
        let mut m = toy();
        assert!(m.set_ensemble(Ensemble::from_phi(5, vec![1; 5]).unwrap()).is_err());
        assert_eq!(m, toy());
    }
}
