//! The bottom-up class hierarchy of the cascades (thesis sect. 6.3.1, algorithm 6): leaf classes
//! are grouped level by level by how alike their discriminative gradient maps are, so that each
//! node's rejectors only have to tell apart branches whose edges differ.
//!
//! At each level, for every current node n (a set of classes C_n), L(C_n, C) is its
//! log-likelihood-ratio map against the union C of all classes ([`crate::train::llr`]), and
//! M_ij = ||L(C_i, C) - L(C_j, C)|| (L2 over pixels, eq. 6.8). Pairs are taken in increasing M
//! until every node is in a cluster:
//!
//! - both nodes unclustered: they form a new cluster;
//! - both in the same cluster: nothing;
//! - one in a cluster: the other joins it;
//! - each in a different cluster: the two clusters merge.
//!
//! The clusters are the next level's nodes; the levels repeat until one node remains. With a
//! similarity threshold, pairs farther apart than it are not taken, a node with no pair under it
//! stays on its own (an outlier class), and when no pair is left under it the remaining nodes
//! become the root's branches. A node may have 2 or more branches.
//!
//! # The fan-out cap (a documented departure)
//!
//! Taken literally, the rule is single linkage run until every node is covered, and the last node
//! to find a partner decides how many pairs are taken before it. On a continuous pose-viewpoint
//! torus every class is about as close to its neighbours as they are to theirs, so the chain of
//! cluster merges (the fourth case) runs round the whole torus: on our rendered 192 classes the
//! first level is one cluster of 188 classes and two pairs, or a single cluster of all 192 once the
//! maps are smoothed (`examples/hierarchy_probe.rs`). The thesis's MoBo hierarchy (112 branches
//! for 64 classes) is nothing like that, and a node with 190 branches makes every cascade test 190
//! rejectors. [`HierarchyOptions::max_branches`] caps the nodes a cluster may gather: a pair is
//! skipped when the join or merge would exceed it (the other cases are unchanged), so each level
//! pairs most nodes with their nearest like-mapped neighbour and the tree gets about log₂ n
//! levels. `None` is the thesis's rule exactly. With a cap of 3 the 64 classes of an 8 x 8 grid
//! get 4 levels and 98 branches (the thesis: 112), a cap of 2 gives 126. The first pairs are
//! mostly the silhouette's real ambiguities rather than torus neighbours: the same view half a
//! cycle apart (the legs swapped, seen from the front or back), or θ and -θ half a cycle apart
//! (mirror images).

use crate::error::{Error, Result};

/// One node: the classes under it and its children (empty for a leaf).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// The leaf classes under this node, ascending.
    pub classes: Vec<usize>,
    /// Child node indices (its branches); empty for a leaf.
    pub children: Vec<usize>,
}

/// The class hierarchy: nodes `0..leaves` are the leaf classes in order, the last node is the root.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Hierarchy {
    /// All nodes, leaves first, then each level's clusters, the root last.
    pub nodes: Vec<Node>,
    /// Number of levels above the leaves.
    pub levels: usize,
}

impl Hierarchy {
    /// The root node's index.
    pub fn root(&self) -> usize {
        self.nodes.len() - 1
    }

    /// Every branch as (parent, child) node indices: the places a rejector is trained.
    pub fn branches(&self) -> Vec<(usize, usize)> {
        self.nodes.iter().enumerate().flat_map(|(p, n)| n.children.iter().map(move |&c| (p, c))).collect()
    }

    /// The branches from the root down to leaf `class`, in order.
    pub fn path(&self, class: usize) -> Vec<(usize, usize)> {
        let mut path = Vec::new();
        let mut node = self.root();
        while !self.nodes[node].children.is_empty() {
            let Some(&child) = self.nodes[node].children.iter().find(|&&c| self.nodes[c].classes.contains(&class))
            else {
                break;
            };
            path.push((node, child));
            node = child;
        }
        path
    }
}

/// The L2 distance between two maps.
fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt()
}

/// Options for [`build`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HierarchyOptions {
    /// The largest M a pair may have to be merged (the thesis's optional outlier threshold).
    pub threshold: Option<f32>,
    /// The most nodes one cluster may gather at a level (see the module docs); at least 2.
    pub max_branches: Option<usize>,
}

impl HierarchyOptions {
    /// Algorithm 6 as the thesis states it: no threshold, no cap.
    pub const THESIS: Self = Self { threshold: None, max_branches: None };
}

impl Default for HierarchyOptions {
    /// No threshold, clusters of at most 3 nodes: on the rendered torus classes this gives a tree
    /// of mostly binary nodes, like the thesis's MoBo hierarchy.
    fn default() -> Self {
        Self { threshold: None, max_branches: Some(3) }
    }
}

/// Builds the hierarchy of `leaves` classes. `llr(classes)` gives L(C_n, C) for a set of classes
/// (`None` if it has no data).
///
/// # Errors
/// [`Error::InvalidOption`] for no leaves, a class without a map, maps of different lengths, a
/// threshold that is NaN or negative, or a cap below 2.
pub fn build(
    leaves: usize,
    llr: impl Fn(&[usize]) -> Option<Vec<f32>>,
    options: &HierarchyOptions,
) -> Result<Hierarchy> {
    let HierarchyOptions { threshold, max_branches } = *options;
    if leaves == 0 {
        return Err(Error::InvalidOption { name: "leaves", value: "0".into(), expected: "at least one class" });
    }
    if max_branches.is_some_and(|k| k < 2) {
        return Err(Error::InvalidOption {
            name: "max_branches",
            value: format!("{max_branches:?}"),
            expected: "at least 2 branches a node",
        });
    }
    let cap = max_branches.unwrap_or(usize::MAX);
    if threshold.is_some_and(|t| t.is_nan() || t < 0.0) {
        return Err(Error::InvalidOption {
            name: "threshold",
            value: format!("{threshold:?}"),
            expected: "a non-negative distance",
        });
    }
    let mut nodes: Vec<Node> = (0..leaves).map(|c| Node { classes: vec![c], children: Vec::new() }).collect();
    let mut current: Vec<usize> = (0..leaves).collect();
    let mut levels = 0;
    while current.len() > 1 {
        let maps: Vec<Vec<f32>> = current
            .iter()
            .map(|&n| {
                llr(&nodes[n].classes).ok_or_else(|| Error::InvalidOption {
                    name: "classes",
                    value: format!("{:?}", nodes[n].classes),
                    expected: "classes with training data (no LLR map)",
                })
            })
            .collect::<Result<_>>()?;
        if maps.iter().any(|m| m.len() != maps[0].len()) {
            return Err(Error::InvalidOption {
                name: "llr maps",
                value: "maps of different lengths".into(),
                expected: "one map size for every node",
            });
        }
        let mut pairs: Vec<(f32, usize, usize)> = Vec::new();
        for i in 0..current.len() {
            for j in i + 1..current.len() {
                pairs.push((distance(&maps[i], &maps[j]), i, j));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        // cluster[i]: the cluster id of current node i; clusters merge by relabelling.
        let mut cluster: Vec<Option<usize>> = vec![None; current.len()];
        let mut size: Vec<usize> = Vec::new();
        for &(m, i, j) in &pairs {
            if cluster.iter().all(Option::is_some) || threshold.is_some_and(|t| m > t) {
                break;
            }
            match (cluster[i], cluster[j]) {
                (None, None) => {
                    cluster[i] = Some(size.len());
                    cluster[j] = Some(size.len());
                    size.push(2);
                }
                (Some(a), Some(b)) if a == b => {}
                (Some(a), None) if size[a] < cap => {
                    cluster[j] = Some(a);
                    size[a] += 1;
                }
                (None, Some(b)) if size[b] < cap => {
                    cluster[i] = Some(b);
                    size[b] += 1;
                }
                (Some(a), Some(b)) if size[a] + size[b] <= cap => {
                    cluster.iter_mut().filter(|c| **c == Some(b)).for_each(|c| *c = Some(a));
                    size[a] += size[b];
                    size[b] = 0;
                }
                _ => {}
            }
        }
        // Group the clustered nodes; unclustered ones carry over alone.
        let mut ids: Vec<usize> = cluster.iter().flatten().copied().collect();
        ids.sort_unstable();
        ids.dedup();
        let mut next: Vec<usize> = Vec::new();
        for id in ids {
            let children: Vec<usize> =
                (0..current.len()).filter(|&i| cluster[i] == Some(id)).map(|i| current[i]).collect();
            let mut classes: Vec<usize> = children.iter().flat_map(|&c| nodes[c].classes.iter().copied()).collect();
            classes.sort_unstable();
            nodes.push(Node { classes, children });
            next.push(nodes.len() - 1);
        }
        let merged_any = !next.is_empty();
        next.extend((0..current.len()).filter(|&i| cluster[i].is_none()).map(|i| current[i]));
        levels += 1;
        if !merged_any {
            // Nothing under the threshold: the remaining nodes become the root's branches.
            let mut classes: Vec<usize> = next.iter().flat_map(|&c| nodes[c].classes.iter().copied()).collect();
            classes.sort_unstable();
            nodes.push(Node { classes, children: next });
            break;
        }
        current = next;
    }
    Ok(Hierarchy { nodes, levels })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic 1D "maps": class k's map is a bump at position `at[k]`.
    fn maps(at: &[f32]) -> impl Fn(&[usize]) -> Option<Vec<f32>> + '_ {
        move |classes: &[usize]| {
            if classes.is_empty() {
                return None;
            }
            // The map of a set is the mean of its members' bumps, like p(E|B).
            Some(
                (0..100)
                    .map(|x| {
                        classes.iter().map(|&c| (-((x as f32 - at[c]) / 3.0).powi(2)).exp()).sum::<f32>()
                            / classes.len() as f32
                    })
                    .collect(),
            )
        }
    }

    #[test]
    fn two_pairs_of_alike_classes_make_two_branches_under_the_root() {
        // Classes 0 and 2 are alike (bumps at 20 and 23), so are 1 and 3 (70 and 72).
        let at = [20.0, 70.0, 23.0, 72.0];
        let h = build(4, maps(&at), &HierarchyOptions::THESIS).unwrap();
        let root = &h.nodes[h.root()];
        assert_eq!(root.classes, vec![0, 1, 2, 3]);
        assert_eq!(root.children.len(), 2);
        let groups: Vec<&Vec<usize>> = root.children.iter().map(|&c| &h.nodes[c].classes).collect();
        assert!(groups.contains(&&vec![0, 2]) && groups.contains(&&vec![1, 3]), "{groups:?}");
        assert_eq!(h.levels, 2);
        assert_eq!(h.branches().len(), 6);
        let path = h.path(3);
        assert_eq!(path.len(), 2);
        assert_eq!(path.last().unwrap().1, 3);
    }

    #[test]
    fn a_chain_of_pairs_merges_clusters_and_nodes_may_have_many_branches() {
        // Five evenly spaced classes: the closest pairs link them all into one cluster at level 1.
        let at = [10.0, 13.0, 16.0, 19.0, 22.0];
        let h = build(5, maps(&at), &HierarchyOptions::THESIS).unwrap();
        assert_eq!(h.levels, 1);
        assert_eq!(h.nodes[h.root()].children.len(), 5);
    }

    #[test]
    fn a_threshold_keeps_an_outlier_apart_until_the_root() {
        // 0, 1 and 2 are close; 3 is far from everything.
        let at = [20.0, 22.0, 24.0, 90.0];
        let close = build(4, maps(&at), &HierarchyOptions::THESIS).unwrap();
        let with = build(4, maps(&at), &HierarchyOptions { threshold: Some(2.0), max_branches: None }).unwrap();
        // Without a threshold the outlier is forced into the first level's one cluster.
        assert_eq!((close.levels, close.nodes[close.root()].children.len()), (1, 4));
        // With one, the three close classes form a node and the outlier reaches the root on its own.
        let root = &with.nodes[with.root()];
        assert_eq!(root.children.len(), 2, "{with:?}");
        assert!(root.children.contains(&3));
        assert!(root.children.iter().any(|&c| with.nodes[c].classes == vec![0, 1, 2]));
        assert!(build(0, maps(&at), &HierarchyOptions::THESIS).is_err());
        assert!(build(4, maps(&at), &HierarchyOptions { threshold: Some(f32::NAN), max_branches: None }).is_err());
        assert!(build(4, |_: &[usize]| None, &HierarchyOptions::THESIS).is_err());
    }

    #[test]
    fn a_cap_stops_the_chain_and_builds_a_deeper_tree() {
        // Eight evenly spaced classes chain into one node without a cap; with clusters of at most
        // two the tree is binary: 8 -> 4 -> 2 -> 1, 14 branches, each node two children of
        // neighbouring classes.
        let at: Vec<f32> = (0..8).map(|k| 10.0 + 3.0 * k as f32).collect();
        let chained = build(8, maps(&at), &HierarchyOptions::THESIS).unwrap();
        assert_eq!((chained.levels, chained.nodes[chained.root()].children.len()), (1, 8));
        let binary = build(8, maps(&at), &HierarchyOptions { threshold: None, max_branches: Some(2) }).unwrap();
        assert_eq!(binary.levels, 3, "{binary:?}");
        assert_eq!(binary.branches().len(), 14);
        for n in &binary.nodes[8..] {
            assert_eq!(n.children.len(), 2);
            let (lo, hi) = (n.classes[0], *n.classes.last().unwrap());
            assert_eq!(hi - lo + 1, n.classes.len(), "a node of non-adjacent classes: {n:?}");
        }
        for c in 0..8 {
            assert_eq!(binary.path(c).len(), 3);
        }
        assert!(build(8, maps(&at), &HierarchyOptions { threshold: None, max_branches: Some(1) }).is_err());
    }

    #[test]
    fn one_class_is_its_own_root() {
        let h = build(1, maps(&[5.0]), &HierarchyOptions::default()).unwrap();
        assert_eq!((h.nodes.len(), h.levels, h.root()), (1, 0, 0));
        assert!(h.branches().is_empty() && h.path(0).is_empty());
    }
}
