"""Compile a knowledge model into the flat arrays the online engine works on.

The online engine handles *tree templates*: every variable has at most one parent, there
is exactly one target variable, it lives on the cell plate, and every spatial kernel is on
the target.  The template is re-rooted at the target (a parent link above it is turned round
with Bayes' rule, which leaves the joint unchanged), so that the target of each cell is the
*core* and everything else hangs below it in *units*: subtrees whose root is a child of the
target.  Copies of a unit are one per cell (a cell-plate unit), one per instance (an
instance-plate unit), or one per reading (a bare reading of the target).  A unit touches
the targets only through its *anchor* factor, a mixture over the kernel window.

Readings that are leaves under a unit node are *channels*: each reading multiplies a
likelihood into that node, so repeated readings combine exactly.

All tables are padded to ``kmax`` states.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import KnowledgeError
from ..language import CELL, Kernel, KnowledgeModel
from .grid import compile_refusal
from .tree_arrays import PlanArrays

__all__ = ["OnlinePlan", "compile_plan", "unsupported_reason"]


@dataclass
class OnlinePlan:
    """Flat description of a tree template tiled over ``rows`` x ``cols`` cells.

    Attributes
    ----------
    target : str
        The core variable (one copy per cell).
    prior : ndarray, shape (K,)
        Prior marginal of the target (after re-rooting).
    node_names : list of str
        Template variable of each unit node; nodes of one unit type are contiguous, root first,
        parents before children.
    node_parent : ndarray of int64, shape (n_nodes,)
        Global index of the parent node, -1 when the parent is the target.
    node_card : ndarray of int64, shape (n_nodes,)
    node_cpt : ndarray, shape (n_nodes, kmax, kmax)
        ``node_cpt[n, y, x] = P(node = x | parent = y)`` (the parent may be the target).
    type_first, type_size : ndarray of int64, shape (n_types,)
        First global node and number of nodes of each unit type.
    type_plate : list of str
        Plate of each unit type.
    type_kernel : ndarray of int64, shape (n_types,)
        Index into the window arrays (the last index is the trivial window).
    type_bare : ndarray of bool, shape (n_types,)
        Whether the unit is a single repeatable reading of the target (one copy per reading).
    chan_names : list of str
        Reading variable of each channel.
    chan_node : ndarray of int64, shape (n_channels,)
        Global node each channel reads.
    chan_card : ndarray of int64
    chan_cpt : ndarray, shape (n_channels, kmax, kmax)
        ``chan_cpt[ch, x, v] = P(reading = v | node = x)``.
    win_idx : ndarray of int64, shape (n_kernels + 1, rows * cols, W)
    win_w : ndarray, shape (n_kernels + 1, rows * cols, W)
        Kernel windows (flat cell indices, -1 padding) and weights.
    """

    rows: int
    cols: int
    target: str
    target_states: tuple[str, ...]
    prior: np.ndarray
    kmax: int
    node_names: list[str]
    node_parent: np.ndarray
    node_card: np.ndarray
    node_cpt: np.ndarray
    type_first: np.ndarray
    type_size: np.ndarray
    type_plate: list[str]
    type_kernel: np.ndarray
    type_bare: np.ndarray
    chan_names: list[str]
    chan_node: np.ndarray
    chan_card: np.ndarray
    chan_cpt: np.ndarray
    win_idx: np.ndarray
    win_w: np.ndarray
    density_target: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def arrays(self) -> PlanArrays:
        """The plan's arrays as the compiled kernels take them (``P`` there, read by field name)."""
        return PlanArrays(prior=self.prior, type_first=self.type_first, type_size=self.type_size,
                          type_kernel=self.type_kernel, node_parent=self.node_parent, node_card=self.node_card,
                          node_cpt=self.node_cpt, chan_node=self.chan_node, chan_card=self.chan_card,
                          chan_cpt=self.chan_cpt, win_idx=self.win_idx, win_w=self.win_w)

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    @property
    def nmax(self) -> int:
        return int(self.type_size.max()) if len(self.type_size) else 1

    def node_of(self, variable: str) -> tuple[int, int]:
        """(unit type, global node) of a unit variable."""
        n = self.node_names.index(variable)
        return self.type_of_node(n), n

    def type_of_node(self, node: int) -> int:
        """The unit type a global node belongs to (types hold contiguous nodes)."""
        return int(np.searchsorted(self.type_first, node, side="right") - 1)

    def type_of_channel(self, channel: int) -> int:
        """The unit type whose node channel ``channel`` reads."""
        return self.type_of_node(int(self.chan_node[channel]))

    def channel_of(self, variable: str) -> int:
        return self.chan_names.index(variable)

    def types_on(self, plate: str) -> list[int]:
        return [t for t, p in enumerate(self.type_plate) if p == plate and not self.type_bare[t]]


def unsupported_reason(model: KnowledgeModel) -> str | None:
    """Why the online engine cannot run ``model`` (None when it can)."""
    return compile_refusal(compile_plan, model)


def _analyse(model: KnowledgeModel) -> tuple[str, dict[str, str | None], dict[str, list[str]]]:
    """Target, re-rooted parent of each variable, and re-rooted children."""
    targets = model.targets
    if len(targets) != 1:
        raise KnowledgeError(f"the online engine needs exactly one target variable, '{model.name}' has "
                             f"{len(targets)} ({', '.join(targets) or 'none'})")
    target = targets[0]
    if model.variables[target].plate != CELL:
        raise KnowledgeError(f"the target '{target}' must live on the cell plate")
    for v in model.variables.values():
        if len(v.parents) > 1:
            raise KnowledgeError(f"the online engine needs a tree template: '{v.name}' has "
                                 f"{len(v.parents)} parents ({', '.join(v.parents)}); use the loopy engine")
        if v.kernel is not None and v.kernel.radius > 0 and v.kernel.parent != target:
            raise KnowledgeError(f"the online engine needs every kernel on the target: '{v.name}' has "
                                 f"a kernel on '{v.kernel.parent}'")
    # undirected tree through the target
    adj: dict[str, list[str]] = {n: [] for n in model.variables}
    for v in model.variables.values():
        for p in v.parents:
            adj[p].append(v.name)
            adj[v.name].append(p)
    parent: dict[str, str | None] = {target: None}
    order = [target]
    for n in order:
        for m in adj[n]:
            if m not in parent:
                parent[m] = n
                order.append(m)
    missing = [n for n in model.variables if n not in parent]
    if missing:
        raise KnowledgeError(f"the online engine needs every variable connected to the target "
                             f"'{target}'; not connected: {', '.join(missing)}")
    children: dict[str, list[str]] = {n: [] for n in model.variables}
    for n in order[1:]:
        children[parent[n]].append(n)  # type: ignore[index]
    return target, parent, children


def _prior_marginals(model: KnowledgeModel) -> dict[str, np.ndarray]:
    """Prior marginal of every variable (tree template: one parent at most)."""
    out: dict[str, np.ndarray] = {}
    for v in model.variables.values():  # topological order
        if not v.parents:
            out[v.name] = v.table.copy()
        else:
            out[v.name] = v.table @ out[v.parents[0]]
    return out


def compile_plan(model: KnowledgeModel, rows: int, cols: int) -> OnlinePlan:
    """Compile ``model`` tiled over ``rows`` x ``cols`` for the online engine.

    Raises
    ------
    KnowledgeError
        When the template is not a tree template (see the module docstring).
    """
    target, parent, children = _analyse(model)
    marg = _prior_marginals(model)
    kmax = max(v.card for v in model.variables.values())
    var = model.variables

    def cpt(child: str) -> np.ndarray:
        """P(child | re-rooted parent), shape (K_parent, K_child)."""
        p = parent[child]
        assert p is not None
        if var[child].parents and var[child].parents[0] == p:  # original direction
            return var[child].table.T.copy()
        # the link is turned round: P(child | p) = P(p | child) P(child) / P(p)
        joint = var[p].table * marg[child][None, :]  # (K_p, K_child)
        denom = joint.sum(axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(denom > 0, joint / np.where(denom > 0, denom, 1.0), 1.0 / var[child].card)
        return out

    def repeatable(n: str) -> bool:
        return var[n].role == "observable" and not model.children[n]

    # unit types: one per child of the target
    node_names: list[str] = []
    node_parent: list[int] = []
    cpts: list[np.ndarray] = []
    type_first: list[int] = []
    type_size: list[int] = []
    type_plate: list[str] = []
    type_kernel_var: list[str] = []
    type_bare: list[bool] = []
    chan_names: list[str] = []
    chan_node: list[int] = []
    chan_cpts: list[np.ndarray] = []
    for root in children[target]:
        first = len(node_names)
        plate = var[root].plate
        stack = [root]
        local: dict[str, int] = {}
        while stack:
            n = stack.pop(0)
            if var[n].plate != plate:
                raise KnowledgeError(f"the online engine needs each subtree below the target on one plate: "
                                     f"'{n}' (plate {var[n].plate}) hangs below '{root}' (plate {plate})")
            p = parent[n]
            if n != root and repeatable(n):
                chan_names.append(n)
                chan_node.append(local[p])  # type: ignore[index]
                chan_cpts.append(cpt(n))
                continue
            kern = var[n].kernel
            if n != root and kern is not None and kern.radius > 0:
                raise KnowledgeError(f"'{n}' has a kernel but is not a child of the target")
            local[n] = len(node_names)
            node_names.append(n)
            node_parent.append(-1 if n == root else local[p])  # type: ignore[index]
            cpts.append(cpt(n))
            stack.extend(children[n])
        type_first.append(first)
        type_size.append(len(node_names) - first)
        type_plate.append(plate)
        k = var[root].kernel
        type_kernel_var.append(root if (k is not None and k.radius > 0 and parent[root] == k.parent
                                        and var[root].parents and var[root].parents[0] == target) else "")
        type_bare.append(repeatable(root))
    # readings of the target itself that have children are not possible (readings are leaves)
    # windows: one per distinct kernel, plus the trivial window
    kernel_vars = sorted({v for v in type_kernel_var if v})
    windows = [_kernel_of(model, v).window_arrays(rows, cols) for v in kernel_vars]
    width = max([w[0].shape[1] for w in windows] + [1])
    n_cells = rows * cols
    win_idx = -np.ones((len(windows) + 1, n_cells, width), dtype=np.int64)
    win_w = np.zeros((len(windows) + 1, n_cells, width))
    for i, (idx, w) in enumerate(windows):
        win_idx[i, :, : idx.shape[1]] = idx
        win_w[i, :, : idx.shape[1]] = w
    win_idx[-1, :, 0] = np.arange(n_cells)
    win_w[-1, :, 0] = 1.0
    type_kernel = np.array([kernel_vars.index(v) if v else len(windows) for v in type_kernel_var], dtype=np.int64)

    def pad(mats: list[np.ndarray]) -> np.ndarray:
        out = np.zeros((max(len(mats), 1), kmax, kmax))
        for i, m in enumerate(mats):
            out[i, : m.shape[0], : m.shape[1]] = m
        return out

    density: dict[str, np.ndarray] = {}
    for p in model.instance_plates:
        d = model.plates[p].density
        if d is None:
            continue
        if d.given is None:
            density[p] = np.full(var[target].card, float(d.probability[0]))
        elif d.given == target:
            density[p] = d.probability.copy()
        else:
            raise KnowledgeError(f"the online engine needs the density of plate '{p}' to be given the "
                                 f"target '{target}' (or nothing), not '{d.given}'")
    return OnlinePlan(
        rows=rows, cols=cols, target=target, target_states=var[target].states,
        prior=marg[target].copy(), kmax=kmax,
        node_names=node_names, node_parent=np.array(node_parent, dtype=np.int64),
        node_card=np.array([var[n].card for n in node_names], dtype=np.int64), node_cpt=pad(cpts),
        type_first=np.array(type_first, dtype=np.int64), type_size=np.array(type_size, dtype=np.int64),
        type_plate=type_plate, type_kernel=type_kernel, type_bare=np.array(type_bare, dtype=bool),
        chan_names=chan_names, chan_node=np.array(chan_node, dtype=np.int64),
        chan_card=np.array([var[n].card for n in chan_names], dtype=np.int64), chan_cpt=pad(chan_cpts),
        win_idx=win_idx, win_w=win_w, density_target=density,
    )


def _kernel_of(model: KnowledgeModel, variable: str) -> Kernel:
    k = model.variables[variable].kernel
    assert k is not None  # only variables with a kernel are listed
    return k
