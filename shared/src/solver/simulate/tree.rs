//! The beliefs the episodes of one [`super::returns`] call have reached,
//! as a tree from the start belief: a node is a belief, its action once
//! chosen, and its children by observation (the action being the node's
//! own). A belief is a function of its parent, the action and the
//! observation (the same sums in the same order, [`super::update`]), and
//! the action a function of the belief, so an episode that comes down a
//! path already taken reads them off the tree instead of computing them
//! again: the same floats, so the same returns. Every episode starts at
//! the root, and early steps repeat most (the start belief every time;
//! on Tag, the beliefs after the first few readings).
//!
//! The tree keeps at most [`MAX_ENTRIES`] belief entries: once full, it
//! keeps what it has and episodes leave it where it ends.

use rustc_hash::FxHashMap;

/// Most `(state, probability)` entries kept over all nodes (16 MiB).
pub(super) const MAX_ENTRIES: usize = 1 << 20;

/// A node's number in the tree.
pub(super) type NodeId = u32;

/// The start belief's node.
pub(super) const ROOT: NodeId = 0;

/// One belief of the tree.
struct Node {
    /// Its entries' range in [`BeliefTree::entries`].
    start: usize,
    end: usize,
    /// The policy's action there, once asked.
    action: Option<usize>,
}

/// The tree (the module's doc).
pub(super) struct BeliefTree {
    /// Every node's belief, one after another.
    entries: Vec<(u32, f64)>,
    nodes: Vec<Node>,
    /// `(parent, observation) -> child`.
    children: FxHashMap<(NodeId, u32), NodeId>,
    /// At most this many entries.
    max_entries: usize,
}

impl BeliefTree {
    /// A tree of the start belief `b0` alone, to hold at most
    /// `max_entries` entries (`b0` is kept whatever its size).
    pub(super) fn new(b0: &[(u32, f64)], max_entries: usize) -> BeliefTree {
        BeliefTree {
            entries: b0.to_vec(),
            nodes: vec![Node {
                start: 0,
                end: b0.len(),
                action: None,
            }],
            children: FxHashMap::default(),
            max_entries,
        }
    }

    /// Node `n`'s belief.
    pub(super) fn belief(&self, n: NodeId) -> &[(u32, f64)] {
        let node = &self.nodes[n as usize];
        &self.entries[node.start..node.end]
    }

    /// Node `n`'s action: `choose` of its belief, the first time only.
    pub(super) fn action(
        &mut self,
        n: NodeId,
        choose: impl FnOnce(&[(u32, f64)]) -> usize,
    ) -> usize {
        let node = &self.nodes[n as usize];
        if let Some(a) = node.action {
            return a;
        }
        let a = choose(&self.entries[node.start..node.end]);
        self.nodes[n as usize].action = Some(a);
        a
    }

    /// The child of `n` after observation `o`, if the tree has it.
    pub(super) fn child(&self, n: NodeId, o: usize) -> Option<NodeId> {
        self.children.get(&(n, o as u32)).copied()
    }

    /// `belief` as the child of `n` after observation `o`; `None` (and
    /// nothing kept) when the tree is full.
    pub(super) fn insert(&mut self, n: NodeId, o: usize, belief: &[(u32, f64)]) -> Option<NodeId> {
        let start = self.entries.len();
        if start + belief.len() > self.max_entries || self.nodes.len() >= NodeId::MAX as usize {
            return None;
        }
        self.entries.extend_from_slice(belief);
        let id = self.nodes.len() as NodeId;
        self.nodes.push(Node {
            start,
            end: self.entries.len(),
            action: None,
        });
        self.children.insert((n, o as u32), id);
        Some(id)
    }
}
