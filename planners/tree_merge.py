"""The best-first merge of a pair's trees into one tree rooted at the goal (thesis 5.4.1, Algorithm 2).

``T_merge`` of the local path correction (:mod:`planners.local_correction`): a Dijkstra
expansion from the goal landmark over both trees' valid edges and their shared connection
states, the two copies of a connection state becoming one node.  The planner's trees are not
touched (other pairs use them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planners.connections import ConnectionSet
from planners.tree_store import Forest

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["MergedTree", "merge_pair_trees"]


@dataclass(frozen=True)
class MergedTree:
    """``T_merge``: a one-tree forest rooted at the goal landmark and the origin of each node."""

    forest: Forest
    source_slot: IntArray
    """Slot in the planner's forest of each merged slot (index = merged slot; -1 unused)."""


def merge_pair_trees(
    forest: Forest,
    connections: ConnectionSet,
    start_tree: int,
    goal_tree: int,
    invalid_nodes: IntArray | None = None,
    invalid_edges: IntArray | None = None,
    extra_edges: tuple[IntArray, IntArray, FloatArray] | None = None,
    root_slot: int | None = None,
    via_trees: tuple[int, ...] = (),
) -> MergedTree:
    """Best-first merge of two trees into one rooted at ``goal_tree``'s root (see the module docstring).

    ``root_slot`` (a slot of either tree): root the merge there instead (the local
    correction's growth roots the robot's side of a cut at the node the robot attaches to).
    ``via_trees``: more trees merged in (a pair's best path may chain several trees through
    their connection nodes when the planner's ``graph_paths`` is on; the merge must hold them).

    The cost of every merged node is its shortest cost to the goal over both trees' valid
    edges (orphaned subtrees included: their edges are valid, only their own root is cut off)
    and shared states; the two copies of a connection state become one node.  ``invalid_nodes``
    (slots) and ``invalid_edges`` (child slots of invalid parent edges) are left out;
    ``extra_edges`` (slot a, slot b, cost) are added (the bypass edges of a local repair).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    trees = sorted({start_tree, goal_tree, *via_trees})
    keep_node = forest.alive & np.isin(forest.tree_ids, trees)
    if invalid_nodes is not None:
        keep_node[invalid_nodes] = False
    members = np.flatnonzero(keep_node)
    local = np.full(forest.used, -1, dtype=np.intp)
    local[members] = np.arange(len(members))
    keep_edge = keep_node.copy()
    if invalid_edges is not None:
        keep_edge[invalid_edges] = False
    child = members[(forest.parents[members] >= 0) & keep_edge[members]]
    child = child[local[forest.parents[child]] >= 0]
    weight = np.maximum(forest.edge_costs[child], 1e-300)
    rows = [local[forest.parents[child]], local[child]]
    cols = [local[child], local[forest.parents[child]]]
    weights = [weight, weight]
    a, b, ta, tb = connections.arrays()
    pair = np.isin(ta, trees) & np.isin(tb, trees) & (ta != tb)
    link_a, link_b = local[a[pair]], local[b[pair]]
    ok = (link_a >= 0) & (link_b >= 0)
    link_a, link_b = link_a[ok], link_b[ok]
    rows += [link_a, link_b]
    cols += [link_b, link_a]
    weights += [np.full(len(link_a), 1e-300)] * 2
    if extra_edges is not None and len(extra_edges[0]):
        ea, eb, ew = local[extra_edges[0]], local[extra_edges[1]], np.maximum(extra_edges[2], 1e-300)
        fine = (ea >= 0) & (eb >= 0)
        rows += [ea[fine], eb[fine]]
        cols += [eb[fine], ea[fine]]
        weights += [ew[fine], ew[fine]]
    k = len(members)
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(k, k))
    root_local = int(local[forest.roots[goal_tree] if root_slot is None else root_slot])
    dist, pred = dijkstra(graph.tocsr(), directed=True, indices=root_local, return_predecessors=True)
    dist = np.asarray(dist, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.intp)
    # a node reached through a link is the twin of its predecessor (the same state): collapse it
    twin = np.zeros(k, dtype=bool)
    via_a = pred[link_b] == link_a
    twin[link_b[via_a]] = True
    via_b = pred[link_a] == link_b
    twin[link_a[via_b]] = True
    # a bypass edge may join the same pair of nodes as a link: only a zero-length step is a twin
    pos_m = forest.positions[members]
    t = np.flatnonzero(twin)
    same = np.linalg.norm(pos_m[t] - pos_m[np.maximum(pred[t], 0)], axis=1) <= 1e-12
    twin[t[~same]] = False
    rep = np.arange(k)
    for _ in range(4):  # a twin's representative is its predecessor's (chains are short)
        t = np.flatnonzero(twin)
        rep[t] = rep[pred[t]]
    reached = np.isfinite(dist)
    keep = np.flatnonzero(reached & ~twin)
    keep = np.concatenate([[root_local], keep[keep != root_local]])
    row_of = np.full(k, -1, dtype=np.intp)
    row_of[keep] = np.arange(len(keep))
    parent_node = np.where(pred[keep] >= 0, rep[np.maximum(pred[keep], 0)], -1)
    parent_row = np.where(parent_node >= 0, row_of[np.maximum(parent_node, 0)], -1)
    parent_row[0] = -1
    edge = np.where(parent_row >= 0, dist[keep] - dist[np.maximum(parent_node, 0)], 0.0)
    src = members[keep]
    merged = Forest(forest.dimension)
    slots = merged.add_tree_bulk(forest.positions[src], parent_row, edge, forest.state_costs[src], dist[keep])
    source = np.full(merged.used, -1, dtype=np.intp)
    source[slots] = src
    return MergedTree(merged, source)
