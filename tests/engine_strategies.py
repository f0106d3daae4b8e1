"""Random tree templates, evidence scenarios and exact references for the belief-engine tests.

Three kinds of input are generated here:

* :func:`tree_templates` -- hypothesis strategy for knowledge files the online engine accepts:
  one target ``L`` on the cell plate, every variable with at most one parent, cell variables
  above and below the target, instance plates whose subtrees hang below the target, sensor
  readings of any latent variable, 2-3 states, random CPTs with no zero, optional densities
  (constant or given the target) and optional spatial kernels on the target;
* :func:`scenarios` (hypothesis) and :func:`mars_scenario` (a seeded numpy Generator) --
  a grid, the instances of each cell and a sequence of events: hard or soft readings,
  evidence on latent variables, surveys for the density model;
* :func:`polytree_networks` -- random pgmpy polytrees (nodes with up to two parents and no
  undirected cycle) with random evidence, for the generic loopy BP.

A scenario is applied to the online engine by :func:`belief_from` and expanded into an
explicit pgmpy network by :func:`expand`, whose exact marginals :func:`exact_marginals`
computes with pgmpy's variable elimination.  A soft reading (a likelihood vector ``lik``
over the states of a copy) becomes, in the expanded network, one more binary child of that
copy with ``P(yes | x) = lik(x) / max(lik)``, observed ``yes``; that is virtual evidence.

The measurements behind docs/engine-accuracy.md (:func:`kernel_accuracy`, :func:`loopy_error`)
and the chi-square goodness-of-fit helpers of the sampler tests live here too, so that the
tests and ``benchmarks/measure_accuracy.py`` compute the same thing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, TypedDict

import numpy as np
import yaml
from hypothesis import strategies as st
from pgmpy.factors.discrete import TabularCPD
from pgmpy.inference import VariableElimination
from pgmpy.models import DiscreteBayesianNetwork

import knowledge
from knowledge import CELL, KnowledgeModel, TiledNetwork, count_node_name, node_name
from knowledge.compiler import COUNT_STATES
from knowledge.inference import Belief

__all__ = [
    "TreeTemplate", "tree_templates", "Read", "Survey", "Scenario", "scenarios", "mars_scenario",
    "Expanded", "expand", "belief_from", "exact_marginals", "belief_marginals", "latent_copies",
    "polytree_networks", "Cell", "SOFT_STATES", "chi_square_critical", "chi_square_statistic",
    "KERNEL_SCENARIO", "KERNEL_VARIABLES", "kernel_accuracy", "BNLEARN_NETWORKS", "BNLEARN_EVIDENCE",
    "read_bif", "forward_sample", "bnlearn_evidence", "loopy_error", "WORLD_INSTANCES", "WORLD_MODELS", "WorldScenario",
    "world_scenario", "world_accuracy",
]

Cell = tuple[int, int]

#: States of the extra child node that carries a soft reading in the expanded network.
SOFT_STATES = ("yes", "no")

_STATE_SETS = (("s0", "s1", "s2"), ("low", "mid", "high"), ("dry", "wet", "flooded"))


# -- random tree templates -------------------------------------------------------------------
@dataclass(frozen=True)
class TreeTemplate:
    """A generated tree-template knowledge file (``text``) and the data it was dumped from."""

    text: str
    data: dict[str, Any]

    def model(self) -> KnowledgeModel:
        """The loaded knowledge model."""
        return knowledge.loads(self.text)


def _normalised(weights: list[int]) -> list[float]:
    """Probabilities w_i / sum(w), the last one 1 - the others (so that they sum to 1)."""
    total = sum(weights)
    probs = [w / total for w in weights[:-1]]
    probs.append(1.0 - math.fsum(probs))
    return probs


@st.composite
def _distribution(draw: st.DrawFn, n: int) -> list[float]:
    return _normalised(draw(st.lists(st.integers(1, 9), min_size=n, max_size=n)))


@st.composite
def _states(draw: st.DrawFn) -> list[str]:
    names = draw(st.sampled_from(_STATE_SETS))
    return list(names[: draw(st.integers(2, 3))])


@st.composite
def tree_templates(draw: st.DrawFn, kernels: bool = False, densities: bool = True,
                   max_plates: int = 2) -> TreeTemplate:
    """A random tree template the online engine accepts (see the module docstring).

    Parameters
    ----------
    kernels : bool
        Whether children of the target may carry a spatial kernel on it (radius 1).
    densities : bool
        Whether instance plates may have a density (constant, or given the target).
    max_plates : int
        Largest number of instance plates.
    """
    states: dict[str, list[str]] = {"L": draw(_states())}
    parent: dict[str, str | None] = {"L": None}
    plate_of: dict[str, str] = {"L": CELL}
    # cell variables: a random tree through L; a new variable hangs below any cell variable,
    # or above one that has no parent yet (the engine turns such links round)
    for name in ("A", "B")[: draw(st.integers(0, 2))]:
        cells = [n for n in parent if plate_of[n] == CELL]
        anchor = draw(st.sampled_from(cells))
        states[name] = draw(_states())
        plate_of[name] = CELL
        if parent[anchor] is None and draw(st.booleans()):
            parent[anchor] = name
            parent[name] = None
        else:
            parent[name] = anchor
    # instance plates: each a subtree whose root is a child of L
    plates: list[str] = []
    for pi in range(draw(st.integers(0, max_plates))):
        plate = ("rock", "plant")[pi]
        plates.append(plate)
        members: list[str] = []
        for k in range(draw(st.integers(1, 3))):
            name = f"{plate[0].upper()}{k}"
            states[name] = draw(_states())
            plate_of[name] = plate
            parent[name] = "L" if not members else draw(st.sampled_from(members))
            members.append(name)
    latents = list(parent)
    variables: dict[str, dict[str, Any]] = {}
    for name in latents:
        spec: dict[str, Any] = {"states": states[name]}
        if name == "L":
            spec["role"] = "target"
        if plate_of[name] != CELL:
            spec["plate"] = plate_of[name]
        p = parent[name]
        if p is None:
            spec["prior"] = draw(_distribution(len(states[name])))
        else:
            spec["parents"] = [p]
            spec["cpt"] = [draw(_distribution(len(states[name]))) for _ in states[p]]
            if kernels and p == "L" and draw(st.booleans()):
                spec["kernel"] = {"parent": "L", "type": "gaussian",
                                  "sigma": draw(st.sampled_from([0.5, 1.0, 2.0])), "radius": 1}
        variables[name] = spec
    readings: dict[str, dict[str, Any]] = {}
    for k in range(draw(st.integers(1, 3))):
        measures = draw(st.sampled_from(latents))
        own = draw(_states())
        readings[f"Z{k}"] = {"measures": measures, "states": own,
                             "cpt": [draw(_distribution(len(own))) for _ in states[measures]]}
    data: dict[str, Any] = {"geoplan": 1, "domain": {"name": "tree", "version": "1"}}
    if plates:
        data["plates"] = {}
        for plate in plates:
            pspec: dict[str, Any] = {"inside": "cell"}
            kind = draw(st.sampled_from(["none", "constant", "given"])) if densities else "none"
            if kind == "constant":
                pspec["density"] = {"probability": draw(st.sampled_from([0.1, 0.3]))}
            elif kind == "given":
                pspec["density"] = {"given": "L", "probability": {
                    s: draw(st.sampled_from([0.05, 0.2, 0.4, 0.6])) for s in states["L"]}}
            data["plates"][plate] = pspec
    order = draw(st.permutations(latents))  # declaration order is free
    data["variables"] = {n: variables[n] for n in order}
    data["sensors"] = {"probe": {"readings": readings}}
    return TreeTemplate(yaml.safe_dump(data, sort_keys=False), data)


# -- scenarios -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Read:
    """One observation: a state index (hard) or a likelihood vector over the states (soft)."""

    variable: str
    cell: Cell
    instance: int | None
    value: int | tuple[float, ...]

    @property
    def soft(self) -> bool:
        return not isinstance(self.value, int)


@dataclass(frozen=True)
class Survey:
    """``subcells`` sub-cells of ``cell`` searched for instances of ``plate``."""

    plate: str
    cell: Cell
    subcells: int


@dataclass
class Scenario:
    """A grid, the instances of every (plate, cell) and the events, in the order they happen."""

    rows: int
    cols: int
    instances: dict[tuple[str, Cell], int] = field(default_factory=dict)
    events: list[Read | Survey] = field(default_factory=list)

    @property
    def cells(self) -> list[Cell]:
        return [(r, c) for r in range(self.rows) for c in range(self.cols)]

    def reordered(self, order: Iterable[int]) -> "Scenario":
        """The same scenario with the events in another order."""
        return Scenario(self.rows, self.cols, dict(self.instances), [self.events[i] for i in order])


def _repeatable(model: KnowledgeModel, name: str) -> bool:
    return model.variables[name].role == "observable" and not model.children[name]


def _copies_of(model: KnowledgeModel, scenario: Scenario, name: str) -> list[tuple[Cell, int | None]]:
    plate = model.variables[name].plate
    out: list[tuple[Cell, int | None]] = []
    for cell in scenario.cells:
        if plate == CELL:
            out.append((cell, None))
        else:
            out.extend((cell, i) for i in range(scenario.instances.get((plate, cell), 0)))
    return out


@st.composite
def _soft(draw: st.DrawFn, n: int) -> tuple[float, ...]:
    w = draw(st.lists(st.integers(0, 9), min_size=n, max_size=n).filter(lambda x: max(x) > 0))
    return tuple(x / 9.0 for x in w)


@st.composite
def scenarios(draw: st.DrawFn, model: KnowledgeModel,
              grids: tuple[Cell, ...] = ((1, 1), (1, 2), (2, 1), (2, 2)),
              max_instances: int = 2, max_events: int = 12) -> Scenario:
    """A random scenario for ``model``: instances, readings (some repeated, some soft),
    evidence on latent copies (at most one event each) and surveys of plates with a density."""
    rows, cols = draw(st.sampled_from(grids))
    sc = Scenario(rows, cols)
    for plate in model.instance_plates:
        for cell in sc.cells:
            n = draw(st.integers(0, max_instances))
            if n:
                sc.instances[(plate, cell)] = n
    candidates = [(name, cell, inst) for name in model.variables
                  for cell, inst in _copies_of(model, sc, name)]
    used: set[tuple[str, Cell, int | None]] = set()
    for _ in range(draw(st.integers(0, max_events))):
        free = [c for c in candidates if c not in used]
        if not free:
            break
        name, cell, inst = draw(st.sampled_from(free))
        card = model.variables[name].card
        value: int | tuple[float, ...]
        value = draw(_soft(card)) if draw(st.integers(0, 2)) == 0 else draw(st.integers(0, card - 1))
        if not _repeatable(model, name):
            used.add((name, cell, inst))
        sc.events.append(Read(name, cell, inst, value))
    for plate in model.instance_plates:
        if model.plates[plate].density is None:
            continue
        for cell in sc.cells:
            if draw(st.booleans()):
                found = sc.instances.get((plate, cell), 0)
                at = draw(st.integers(0, len(sc.events)))
                sc.events.insert(at, Survey(plate, cell, found + draw(st.integers(0, 5))))
    return sc


FEATURES = ("Z_colour", "Z_size", "Z_circularity")


def _random_value(rng: np.random.Generator, card: int, p_soft: float) -> int | tuple[float, ...]:
    if rng.random() < p_soft:
        w = rng.random(card)
        w[rng.integers(card)] += 0.05  # never all zero
        return tuple(float(x) for x in w)
    return int(rng.integers(card))


def mars_scenario(rows: int, cols: int, rng: np.random.Generator, rocks: tuple[int, int] = (2, 3),
                  p_feature: float = 0.8, p_repeat: float = 0.3, p_soft: float = 0.25,
                  p_uv: float = 0.5, shuffle: bool = True) -> Scenario:
    """Random evidence on a Mars tiling: ``rocks`` (low, high) rocks per cell, each feature
    read with probability ``p_feature`` (then again with ``p_repeat``), a UV reading per cell
    with probability ``p_uv`` (then again with ``p_repeat``); ``p_soft`` of the readings soft."""
    sc = Scenario(rows, cols)
    for cell in sc.cells:
        n = int(rng.integers(rocks[0], rocks[1] + 1))
        if n:
            sc.instances[("rock", cell)] = n
        for i in range(n):
            for z in FEATURES:
                if rng.random() < p_feature:
                    sc.events.append(Read(z, cell, i, _random_value(rng, 3, p_soft)))
                    if rng.random() < p_repeat:
                        sc.events.append(Read(z, cell, i, _random_value(rng, 3, p_soft)))
        if rng.random() < p_uv:
            sc.events.append(Read("U", cell, None, _random_value(rng, 3, p_soft)))
            if rng.random() < p_repeat:
                sc.events.append(Read("U", cell, None, _random_value(rng, 3, p_soft)))
    if shuffle:
        sc.events = [sc.events[i] for i in rng.permutation(len(sc.events))]
    return sc


# -- the online engine -----------------------------------------------------------------------
def belief_from(model: KnowledgeModel, scenario: Scenario, mode: str = "update") -> Belief:
    """A belief with the scenario's instances and events folded in, in order.

    ``mode``: ``"update"`` (one :meth:`Belief.update` per reading) or ``"view"`` (consecutive
    readings of one copy with distinct variables folded in by one :meth:`Belief.update_view`).
    """
    belief = Belief(model, scenario.rows, scenario.cols)
    for (plate, cell), n in sorted(scenario.instances.items()):
        for _ in range(n):
            belief.add_instance(plate, cell)
    pending: list[Read] = []

    def flush() -> None:
        if pending:
            belief.update_view(pending[0].cell, {e.variable: _value(e) for e in pending}, pending[0].instance)
            pending.clear()

    for e in scenario.events:
        if isinstance(e, Survey):
            flush()
            belief.survey(e.plate, e.cell, e.subcells)
        elif mode == "update":
            belief.update(e.variable, e.cell, _value(e), instance=e.instance)
        else:
            same = pending and (pending[0].cell, pending[0].instance) == (e.cell, e.instance) \
                and e.variable not in {p.variable for p in pending}
            if not same:
                flush()
            pending.append(e)
    flush()
    return belief


def _value(e: Read) -> int | np.ndarray:
    return e.value if isinstance(e.value, int) else np.asarray(e.value, dtype=float)


def latent_copies(model: KnowledgeModel, scenario: Scenario) -> dict[str, tuple[str, Cell, int | None]]:
    """Every latent copy of the tiling (not the readings): node name -> (variable, cell, instance)."""
    out = {}
    for name, v in model.variables.items():
        if _repeatable(model, name):
            continue
        for cell, inst in _copies_of(model, scenario, name):
            out[node_name(name, cell, inst if v.plate != CELL else None)] = (name, cell, inst)
    return out


def belief_marginals(belief: Belief, copies: dict[str, tuple[str, Cell, int | None]]) -> dict[str, np.ndarray]:
    """The belief's marginal of each latent copy."""
    return {n: belief.marginal(v, cell, inst) for n, (v, cell, inst) in copies.items()}


# -- the expanded network and its exact marginals ---------------------------------------------
@dataclass
class Expanded:
    """An expanded network with the scenario's evidence (soft readings as extra children)."""

    net: DiscreteBayesianNetwork
    evidence: dict[str, str]
    tiled: TiledNetwork


def expand(model: KnowledgeModel, scenario: Scenario) -> Expanded:
    """The scenario as an explicit pgmpy network (:meth:`TiledNetwork.to_pgmpy`) and evidence."""
    tiled = model.tile(scenario.rows, scenario.cols)
    for (plate, cell), n in sorted(scenario.instances.items()):
        for _ in range(n):
            tiled.add_instance(plate, cell)
    copy_of: list[str] = []
    seen: dict[tuple[str, Cell, int | None], int] = {}
    for e in scenario.events:
        if isinstance(e, Survey):
            tiled.survey(e.plate, e.cell, e.subcells)
            continue
        inst = e.instance if model.variables[e.variable].plate != CELL else None
        key = (e.variable, e.cell, inst)
        if _repeatable(model, e.variable):
            k = seen.get(key, 0)
            if k:
                tiled.add_reading(e.variable, e.cell, inst)
            seen[key] = k + 1
        else:
            k = 0
        copy_of.append(node_name(e.variable, e.cell, inst, k))
    net = tiled.to_pgmpy()
    evidence: dict[str, str] = {}
    for plate, cell in tiled.surveys:
        name = count_node_name(plate, cell)
        if name in net:  # a density given a cell variable: the count is evidence
            evidence[name] = COUNT_STATES[0]
    reads = [e for e in scenario.events if isinstance(e, Read)]
    for j, (e, name) in enumerate(zip(reads, copy_of)):
        states = list(model.variables[e.variable].states)
        if not e.soft:
            assert isinstance(e.value, int)  # what ``soft`` means
            evidence[name] = states[e.value]
            continue
        lik = np.asarray(e.value, dtype=float)
        lik = lik / lik.max()
        soft = f"soft_{j}"
        net.add_node(soft)
        net.add_edge(name, soft)
        net.add_cpds(TabularCPD(soft, 2, np.vstack([lik, 1.0 - lik]), evidence=[name],
                                evidence_card=[len(states)],
                                state_names={soft: list(SOFT_STATES), name: states}))
        evidence[soft] = SOFT_STATES[0]
    return Expanded(net, evidence, tiled)


def exact_marginals(net: DiscreteBayesianNetwork, evidence: dict[str, str],
                    names: Iterable[str]) -> dict[str, np.ndarray]:
    """Marginals by pgmpy's variable elimination, in the order of each node's states
    (a node with hard evidence gets its indicator vector)."""
    ve = VariableElimination(net)
    out = {}
    for n in names:
        states = list(net.get_cpds(n).state_names[n])
        if n in evidence:
            out[n] = np.eye(len(states))[states.index(evidence[n])]
            continue
        f = ve.query([n], evidence=evidence, show_progress=False)
        got = list(f.state_names[n])
        out[n] = np.array([f.values[got.index(s)] for s in states])
    return out


# -- random polytrees ------------------------------------------------------------------------
@st.composite
def polytree_networks(draw: st.DrawFn, max_nodes: int = 8) -> tuple[DiscreteBayesianNetwork, dict[str, str]]:
    """A random polytree (up to two parents per node, no undirected cycle) and random evidence.

    Nodes are added one at a time; each new node links to up to two earlier nodes of distinct
    connected components, so the skeleton stays a forest; each link points either way, as
    long as no node gets more than two parents.
    """
    n = draw(st.integers(2, max_nodes))
    names = [f"X{i}" for i in range(n)]
    card = {v: draw(st.integers(2, 3)) for v in names}
    parents: dict[str, list[str]] = {v: [] for v in names}
    component = {v: i for i, v in enumerate(names)}
    for i, v in enumerate(names[1:], start=1):
        earlier = names[:i]
        links = draw(st.lists(st.sampled_from(earlier), max_size=2, unique_by=lambda u: component[u]))
        for u in links:
            if draw(st.booleans()) and len(parents[v]) < 2:
                parents[v].append(u)
            elif len(parents[u]) < 2:
                parents[u].append(v)
            else:
                continue
            old = component[u]
            for w in names:
                if component[w] == old:
                    component[w] = component[v]
    net = DiscreteBayesianNetwork()
    net.add_nodes_from(names)
    for v in names:
        net.add_edges_from((p, v) for p in parents[v])
    cpds = []
    for v in names:
        n_cols = math.prod(card[p] for p in parents[v])
        cols = [draw(_distribution(card[v])) for _ in range(n_cols)]
        values = np.array(cols).T.reshape(card[v], n_cols)
        state_names = {u: [f"{u}s{k}" for k in range(card[u])] for u in [v, *parents[v]]}
        cpds.append(TabularCPD(v, card[v], values, evidence=parents[v] or None,
                               evidence_card=[card[p] for p in parents[v]] or None, state_names=state_names))
    net.add_cpds(*cpds)
    evidence = {}
    for v in names:
        if draw(st.integers(0, 2)) == 0:
            evidence[v] = f"{v}s{draw(st.integers(0, card[v] - 1))}"
    if len(evidence) == n:  # keep one node to query
        del evidence[draw(st.sampled_from(names))]
    return net, evidence


# -- goodness of fit ------------------------------------------------------------------------
def _normal_upper_quantile(p: float) -> float:
    """z with P(N(0, 1) > z) = p, by bisection on erfc."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * math.erfc(mid / math.sqrt(2.0)) > p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def chi_square_critical(df: int, p: float = 0.001) -> float:
    """Upper ``p`` quantile of the chi-square distribution with ``df`` degrees of freedom,
    by the Wilson-Hilferty approximation: (X / df)^(1/3) is nearly normal with mean
    1 - 2 / (9 df) and variance 2 / (9 df)."""
    z = _normal_upper_quantile(p)
    a = 2.0 / (9.0 * df)
    return df * (1.0 - a + z * math.sqrt(a)) ** 3


def chi_square_statistic(observed: np.ndarray, expected_p: np.ndarray, min_expected: float = 5.0) -> tuple[float, int]:
    """Pearson's statistic of ``observed`` counts against probabilities ``expected_p``.

    Outcomes whose expected count is below ``min_expected`` are pooled into one bin (the
    usual validity condition of the test).  Returns (statistic, degrees of freedom).
    """
    observed = np.asarray(observed, dtype=float).ravel()
    p = np.asarray(expected_p, dtype=float).ravel()
    n = observed.sum()
    expected = n * p / p.sum()
    small = expected < min_expected
    obs = list(observed[~small])
    exp = list(expected[~small])
    if small.any():
        obs.append(observed[small].sum())
        exp.append(expected[small].sum())
    obs_a, exp_a = np.array(obs), np.array(exp)
    if exp_a[-1] <= 0:  # pooled bin of outcomes that cannot happen
        if obs_a[-1] > 0:
            return math.inf, max(len(obs_a) - 2, 1)
        obs_a, exp_a = obs_a[:-1], exp_a[:-1]
    stat = float(((obs_a - exp_a) ** 2 / exp_a).sum())
    return stat, len(obs_a) - 1


# -- measured accuracy (used by the tests and by benchmarks/measure_accuracy.py) ---------------
class ScenarioOptions(TypedDict, total=False):
    """Keyword options of :func:`mars_scenario`."""

    rocks: tuple[int, int]
    p_feature: float
    p_repeat: float
    p_soft: float
    p_uv: float
    shuffle: bool


#: The random evidence of the kernel-accuracy measurements (see :func:`mars_scenario`).
KERNEL_SCENARIO: ScenarioOptions = {"rocks": (0, 2), "p_feature": 0.8, "p_repeat": 0.3, "p_soft": 0.25, "p_uv": 0.5}
#: Variables whose marginals the kernel measurements compare.
KERNEL_VARIABLES = ("L", "B", "R")


def kernel_accuracy(model: KnowledgeModel, size: int, seed: int, generic: bool = False) -> dict[str, float]:
    """Errors of the online engine and of ``refine()`` against VE on a ``size`` x ``size`` tiling.

    Returns ``{"online L": max abs error over the L copies, ..., "loopy R": ...}`` for the
    variables of :data:`KERNEL_VARIABLES`, the number of ``refine()`` sweeps, and with
    ``generic`` the largest difference between ``refine()`` and :func:`loopy_bp` on the
    expanded network (``"refine vs loopy_bp"``).
    """
    from knowledge.inference.loopy import loopy_bp

    sc = mars_scenario(size, size, np.random.default_rng(seed), **KERNEL_SCENARIO)
    copies = {n: c for n, c in latent_copies(model, sc).items() if c[0] in KERNEL_VARIABLES}
    ex = expand(model, sc)
    exact = exact_marginals(ex.net, ex.evidence, copies)
    belief = belief_from(model, sc)
    online = belief_marginals(belief, copies)
    res = belief.refine(tol=1e-10, max_iter=500)
    if not res.converged:
        raise AssertionError(f"refine() did not converge on {size} x {size}, seed {seed}: {res}")
    loopy = belief_marginals(belief, copies)
    out: dict[str, float] = {"sweeps": float(res.iterations)}
    for v in KERNEL_VARIABLES:
        names = [n for n, c in copies.items() if c[0] == v]
        out[f"online {v}"] = max((float(np.abs(online[n] - exact[n]).max()) for n in names), default=0.0)
        out[f"loopy {v}"] = max((float(np.abs(loopy[n] - exact[n]).max()) for n in names), default=0.0)
    if generic:
        lbp = loopy_bp(ex.net, ex.evidence, tol=1e-10, max_iter=1000)
        if not lbp.converged:
            raise AssertionError(f"loopy_bp did not converge on {size} x {size}, seed {seed}")
        diff = 0.0
        for n, (v, _, _) in copies.items():
            states = model.variables[v].states
            ref = np.array([lbp.marginals[n][s] for s in states])
            diff = max(diff, float(np.abs(loopy[n] - ref).max()))
        out["refine vs loopy_bp"] = diff
    return out


#: The bnlearn networks of the loopy-BP measurements, and evidence nodes per evidence set.
BNLEARN_NETWORKS = ("asia", "alarm", "child", "insurance")
BNLEARN_EVIDENCE = (0, 2, 4, 6)


def read_bif(path: str) -> DiscreteBayesianNetwork:
    """A gzipped BIF file as a pgmpy network."""
    import gzip

    from pgmpy.readwrite import BIFReader

    with gzip.open(path, "rt") as fh:
        return BIFReader(string=fh.read()).get_model()


def forward_sample(net: DiscreteBayesianNetwork, rng: np.random.Generator) -> dict[str, str]:
    """One joint configuration drawn from ``net`` (ancestral sampling)."""
    import networkx as nx

    out: dict[str, str] = {}
    for node in nx.topological_sort(net):
        cpd = net.get_cpds(node)
        values = np.asarray(cpd.get_values(), dtype=float)
        col = 0
        for p, card in zip(cpd.variables[1:], cpd.cardinality[1:]):
            col = col * int(card) + list(cpd.state_names[p]).index(out[p])
        p = values[:, col]
        out[node] = list(cpd.state_names[node])[int(rng.choice(len(p), p=p / p.sum()))]
    return out


def bnlearn_evidence(net: DiscreteBayesianNetwork, seed: int, n: int) -> dict[str, str]:
    """Evidence on ``n`` random nodes of a configuration drawn from the network (so it is possible)."""
    rng = np.random.default_rng(seed)
    sample = forward_sample(net, rng)
    nodes = sorted(net.nodes())
    chosen: np.ndarray | list[int] = rng.choice(len(nodes), size=n, replace=False) if n else []
    return {nodes[int(i)]: sample[nodes[int(i)]] for i in chosen}


def loopy_error(net: DiscreteBayesianNetwork, evidence: dict[str, str]) -> tuple[float, bool]:
    """Largest |loopy_bp - VE| over every state of every unobserved node, and whether BP converged."""
    from knowledge.inference.loopy import loopy_bp

    res = loopy_bp(net, evidence)
    names = [n for n in net.nodes() if n not in evidence]
    exact = exact_marginals(net, evidence, names)
    err = 0.0
    for n in names:
        states = list(net.get_cpds(n).state_names[n])
        got = np.array([res.marginals[n][s] for s in states])
        err = max(err, float(np.abs(got - exact[n]).max()))
    return err, res.converged


# -- worlds drawn from the model (benchmarks/measure_accuracy.py, tests/test_engine_accuracy.py)
#: Instances of each plate read in every cell of a drawn world: low, high (uniform), at most
#: as many as the world holds there.
WORLD_INSTANCES = (1, 3)
#: The models of the drawn-world measurements: path (from the repository root), the
#: sub-grid the world is drawn on (the mission's, which the density assumes), and the
#: probability that a cell reading is taken in a cell (default 1).
WORLD_MODELS: dict[str, tuple[str, int, dict[str, float]]] = {
    "mars": ("domains/mars", 20, {}),                 # 0.005 x 20 x 20 = 2 rocks per cell
    "plant": ("benchmarks/models/plant.yaml", 10, {}),  # 0.04 x 10 x 10 = 4 plants per cell
    "landcover": ("benchmarks/models/landcover.yaml", 1, {"Z_cover": 0.25}),  # probe in 1 cell of 4
}


@dataclass
class WorldScenario:
    """Evidence drawn from a world sampled from the model, grouped as it is read: one group
    per instance (all its readings at once) and one per cell (its cell readings)."""

    scenario: Scenario
    groups: list[tuple[Cell, int | None, dict[str, int]]]


def _reading_vars(model: KnowledgeModel, plate: str) -> list[str]:
    return [n for n, v in model.variables.items() if _repeatable(model, n) and v.plate == plate]


def world_scenario(model: KnowledgeModel, size: int, rng: np.random.Generator, subgrid: int,
                   p_cell: dict[str, float] | None = None,
                   instances: tuple[int, int] = WORLD_INSTANCES) -> WorldScenario:
    """A ``size`` x ``size`` world drawn from the model and readings drawn through the sensors.

    The cell variables and the instances with their true features come from
    :func:`geoplan.world.generate_world` (``regions=None``: the targets are sampled through
    the network, kernels included); in each cell, ``instances`` (low, high) of the world's
    instances of each plate are kept (a uniform count, capped by what the cell holds) and each
    is read once with every reading of its plate; each cell reading is taken in a cell with
    probability ``p_cell[name]`` (default 1).  Readings are drawn from the sensor CPTs given
    the true state they measure; the groups are read in a random order.
    """
    from geoplan.world import generate_world

    world = generate_world(model, size, size, subgrid, rng, regions=None)
    sc = Scenario(size, size)
    groups: list[tuple[Cell, int | None, dict[str, int]]] = []

    def draw(z: str, true: int) -> int:
        col = np.asarray(model.variables[z].table)[:, int(true)]
        return int(rng.choice(len(col), p=col / col.sum()))

    for plate in model.instance_plates:
        table = world.instances[plate]
        zs = _reading_vars(model, plate)
        for cell in sc.cells:
            here = np.nonzero((table.cell[:, 0] == cell[0]) & (table.cell[:, 1] == cell[1]))[0]
            n = min(int(rng.integers(instances[0], instances[1] + 1)), len(here))
            if n:
                sc.instances[(plate, cell)] = n
            for i, k in enumerate(here[:n]):
                groups.append((cell, i, {z: draw(z, table.values[model.variables[z].parents[0]][k])
                                         for z in zs}))
    p_cell = p_cell or {}
    zs = _reading_vars(model, CELL)
    for cell in sc.cells:
        got = {z: draw(z, world.cells[model.variables[z].parents[0]][cell])
               for z in zs if rng.random() < p_cell.get(z, 1.0)}
        if got:
            groups.append((cell, None, got))
    groups = [groups[i] for i in rng.permutation(len(groups))]
    for cell, inst, got in groups:
        sc.events.extend(Read(z, cell, inst, v) for z, v in got.items())
    return WorldScenario(sc, groups)


def _fill(belief: Any, ws: WorldScenario) -> None:
    for (plate, cell), n in sorted(ws.scenario.instances.items()):
        for _ in range(n):
            belief.add_instance(plate, cell)
    for cell, inst, got in ws.groups:
        belief.update_view(cell, got, instance=inst)


def _target_errors(model: KnowledgeModel, belief: Any, exact: dict[str, np.ndarray], size: int) -> np.ndarray:
    errs = [np.abs(belief.marginal(t, (r, c)) - exact[node_name(t, (r, c))])
            for t in model.targets for r in range(size) for c in range(size)]
    return np.concatenate(errs)


def world_accuracy(model: KnowledgeModel, ws: WorldScenario, seed: int, tree: bool = False,
                   tol: float = 1e-9, plan: Any = None) -> dict[str, Any]:
    """Errors of the general engine's target marginals against VE on one drawn world.

    Returns ``"cluster"``: |error| of every target state of every cell for loopy BP's fixed
    point (the general engine with its exact solver off; readings folded in group by group,
    each update converged to 1e-6); ``"held"``: the same for the belief a mission holds
    (exact where the grid is small enough, docs/model.md section 8.7; loopy BP elsewhere) and
    ``"exact"``: whether that one was exact;
    ``"prior"``: the same after all the evidence is folded in at once (messages start from
    the prior) and refined to ``tol``; ``"random"``: that refine restarted from random
    messages (``rng=default_rng(seed)``); ``"gap"``: the largest difference between the two
    refined beliefs (two fixed points when above 1e-4); with ``tree`` also ``"tree"``, the
    tree engine's ``refine()`` (Mars-shaped models only).  ``plan``: the compiled plan the
    general engine runs (default: the model's own).
    """
    from knowledge.inference import ClusterBelief

    size = ws.scenario.rows
    ex = expand(model, ws.scenario)
    names = [node_name(t, (r, c)) for t in model.targets for r in range(size) for c in range(size)]
    exact = exact_marginals(ex.net, ex.evidence, names)
    out: dict[str, Any] = {}
    seq = ClusterBelief(model, size, size, plan=plan, exact=False)
    _fill(seq, ws)
    out["cluster"] = _target_errors(model, seq, exact, size)
    held = ClusterBelief(model, size, size, plan=plan)
    _fill(held, ws)
    out["held"] = _target_errors(model, held, exact, size)
    out["exact"] = held.is_exact
    prior = ClusterBelief(model, size, size, plan=plan, exact=False)
    with prior.deferred():
        _fill(prior, ws)
    res = prior.refine(tol=tol, max_iter=5000)
    if not res.converged:
        raise AssertionError(f"refine() from the prior did not converge (seed {seed}): {res}")
    out["prior"] = _target_errors(model, prior, exact, size)
    rand = prior.copy()
    res = rand.refine(tol=tol, max_iter=5000, rng=np.random.default_rng(seed))
    if not res.converged:
        raise AssertionError(f"refine() from random messages did not converge (seed {seed}): {res}")
    out["random"] = _target_errors(model, rand, exact, size)
    out["gap"] = max(float(np.abs(prior.marginal(t, (r, c)) - rand.marginal(t, (r, c))).max())
                     for t in model.targets for r in range(size) for c in range(size))
    if tree:
        b = Belief(model, size, size)
        _fill(b, ws)
        res = b.refine(tol=1e-10, max_iter=5000)
        if not res.converged:
            raise AssertionError(f"the tree engine's refine() did not converge (seed {seed}): {res}")
        out["tree"] = _target_errors(model, b, exact, size)
    return out
