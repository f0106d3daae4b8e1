"""The three bundles of arrays the tree engine's compiled kernels take, as named tuples.

:mod:`knowledge.inference.kernels` and the compiled rollout (:mod:`geoplan.planners._rollout`)
take a tree-engine belief's arrays as three arguments, read by field name:

- :class:`StateArrays` ``S``: the belief's state (per cell and per unit copy), built by
  ``TreeState._S()`` afresh at each call (growing the copies replaces the per-copy arrays);
- :class:`PlanArrays` ``P``: the compiled plan's read-only arrays (``OnlinePlan.arrays``);
- :class:`ScratchArrays` ``W``: buffers the kernels overwrite, built once per belief.

numba compiles a typed ``NamedTuple`` like a plain tuple (a field read by name is the same
static read as one by position), so naming the fields costs nothing inside compiled code.
Passing one *from Python* does cost: numba's dispatcher types a named tuple on a slow path,
about 12 microseconds more per call than a plain tuple of the same arrays (measured on the
Mars belief), which the single updates and every rollout would pay.  So the compiled entry
points called from Python take plain tuples in the fields' order (``tuple(S)``, or
``TreeState._plain()``) and name them on entry (``StateArrays(*state)``); the inline helpers
and everything inside compiled code take the named tuples.  The shapes and meanings are in
:mod:`knowledge.inference.kernels` and :class:`~knowledge.inference.plan.OnlinePlan`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["StateArrays", "PlanArrays", "ScratchArrays"]


class StateArrays(NamedTuple):
    """A tree-engine belief's state (``S``): unit copies first, then the targets of each cell."""

    #: (copies,) int64: unit type of each copy
    copy_type: np.ndarray
    #: (copies,) int64: flat cell of each copy
    copy_cell: np.ndarray
    #: (copies, nmax, kmax): evidence of each unit node (readings multiplied in)
    lam: np.ndarray
    #: (copies, W, K): message of each copy to each cell of its kernel window
    msg: np.ndarray
    #: (copies, K): the copy's likelihood of its own evidence given the target, P(e_c | L = l)
    gst: np.ndarray
    #: (cells, K): the target's evidence (product of the non-zero factors, maximum 1)
    ev: np.ndarray
    #: (cells, K) int64: count of zero factors in ``ev``
    zc: np.ndarray
    #: (cells, K): the target's marginal
    marg: np.ndarray
    #: (cells,): cached entropy of ``marg`` (bits)
    ent: np.ndarray


class PlanArrays(NamedTuple):
    """The compiled plan's arrays (``P``; see :class:`~knowledge.inference.plan.OnlinePlan`)."""

    #: (K,): prior of the target
    prior: np.ndarray
    #: (types,) int64: first global node of each unit type
    type_first: np.ndarray
    #: (types,) int64: number of nodes of each unit type
    type_size: np.ndarray
    #: (types,) int64: kernel window of each unit type (index into ``win_idx``)
    type_kernel: np.ndarray
    #: (nodes,) int64: global parent node (-1: the target)
    node_parent: np.ndarray
    #: (nodes,) int64: states of each node
    node_card: np.ndarray
    #: (nodes, kmax, kmax): P(node = x | parent = y) as ``[n, y, x]``
    node_cpt: np.ndarray
    #: (channels,) int64: global node each channel reads
    chan_node: np.ndarray
    #: (channels,) int64: states of each channel's reading
    chan_card: np.ndarray
    #: (channels, kmax, kmax): P(reading = v | node = x) as ``[ch, x, v]``
    chan_cpt: np.ndarray
    #: (kernels + 1, cells, W) int64: flat cells of each window (-1 padding)
    win_idx: np.ndarray
    #: (kernels + 1, cells, W): weights of each window
    win_w: np.ndarray


class ScratchArrays(NamedTuple):
    """Buffers the kernels overwrite (``W``); their contents mean nothing between calls."""

    #: (nmax, kmax): lambda of each node in an upward pass
    buf: np.ndarray
    #: (W, max(kmax, 2K)): cavity beliefs and cavity evidence of a window
    cav: np.ndarray
    #: (W, K): new messages to a window
    mu: np.ndarray
    #: (W,): expectations of the unit likelihood under each cavity
    expect: np.ndarray
    #: (W,): normalisers of the new marginals
    norm: np.ndarray
    #: (nmax, kmax): a copy's lam before an update (restored when it fails)
    saved: np.ndarray
    #: (K,): a unit's likelihood given the target
    g: np.ndarray
    #: (nmax,) int64: states drawn for a unit's nodes
    states: np.ndarray
    #: (max(channels, 1), kmax): likelihood rows of readings (and a draw's weights)
    liks: np.ndarray
