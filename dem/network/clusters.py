"""Connected components of the network (compiled union-find): which elements an electrode reaches."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _root(parent, v):  # pragma: no cover - compiled
    while parent[v] != v:
        parent[v] = parent[parent[v]]  # path halving
        v = parent[v]
    return v


@numba.njit(cache=True)
def clusters(n_nodes, ei, ej):  # pragma: no cover - compiled
    """Connected components of the graph with edges ``(ei[k], ej[k])`` on ``n_nodes`` nodes: each node's
    label, the components numbered in the order of their lowest node (as ``scipy.sparse.csgraph.
    connected_components`` numbers them).  Union-find, each root its set's lowest node: 4.6x faster than building
    scipy's adjacency matrix and searching it (484 -> 105 ms at a million elements, one after the other)."""
    parent = np.arange(n_nodes)
    for k in range(ei.shape[0]):
        a, b = _root(parent, ei[k]), _root(parent, ej[k])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    label = np.empty(n_nodes, dtype=np.int32)
    count = 0
    for v in range(n_nodes):
        r = _root(parent, v)
        if r == v:
            label[v] = count
            count += 1
        else:
            label[v] = label[r]  # r < v: labelled already
    return label
