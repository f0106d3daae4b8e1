"""The parsed form of a knowledge file: plain, immutable descriptions of a domain.

These classes know nothing about YAML or pgmpy.  The loader (:mod:`knowledge.loader`)
builds them from a file; the compiler (:mod:`knowledge.compiler`) turns them into networks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from .names import CELL

if TYPE_CHECKING:  # pragma: no cover
    from pgmpy.models import DiscreteBayesianNetwork

    from .compiler import TiledNetwork

__all__ = [
    "ROLES", "CELL", "Domain", "Kernel", "Density", "Plate", "Variable", "Sensor", "KnowledgeModel",
]

#: The roles a variable can play.
ROLES = ("target", "latent", "observable")


@dataclass(frozen=True)
class Domain:
    """Metadata of a domain."""

    name: str
    version: str
    description: str = ""
    authors: tuple[str, ...] = ()
    references: tuple[str, ...] = ()


@dataclass(frozen=True)
class Kernel:
    """A spatial kernel on a child/parent pair (docs/model.md section 5).

    The child at cell c depends on ``parent`` in each cell j of the window N(c) of cells
    within Chebyshev distance ``radius`` (clipped at the border) through the mixture

        P(X_c | L_N(c), U) = sum_j w_cj P(X | L_j, U),
        w_cj = exp(-d(c,j)^2 / (2 sigma^2)) / sum_k exp(-d(c,k)^2 / (2 sigma^2)).
    """

    parent: str
    sigma: float
    radius: int
    type: str = "gaussian"

    def window(self, cell: tuple[int, int], rows: int, cols: int) -> tuple[list[tuple[int, int]], np.ndarray]:
        """Cells of the clipped window of ``cell`` (row-major order) and their weights.

        Returns
        -------
        cells : list of (row, col)
        weights : ndarray, shape (len(cells),), summing to 1
        """
        r0, c0 = cell
        cells = [
            (r, c)
            for r in range(max(0, r0 - self.radius), min(rows, r0 + self.radius + 1))
            for c in range(max(0, c0 - self.radius), min(cols, c0 + self.radius + 1))
        ]
        d2 = np.array([(r - r0) ** 2 + (c - c0) ** 2 for r, c in cells], dtype=float)
        w = np.exp(-d2 / (2.0 * self.sigma**2))
        return cells, w / w.sum()

    def window_arrays(self, rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
        """The windows of every cell of a ``rows`` x ``cols`` grid as padded arrays.

        Returns
        -------
        index : ndarray of int64, shape (rows * cols, W)
            Flat cell indices (``r * cols + c``) of each window (row-major), padded with -1.
        weight : ndarray of float64, shape (rows * cols, W)
            The normalised weights, 0 on padding.

        >>> idx, w = Kernel("L", sigma=1.0, radius=1).window_arrays(1, 3)
        >>> idx.tolist()
        [[0, 1, -1], [0, 1, 2], [1, 2, -1]]
        """
        wins = [self.window((r, c), rows, cols) for r in range(rows) for c in range(cols)]
        width = max(len(cells) for cells, _ in wins)
        index = -np.ones((len(wins), width), dtype=np.int64)
        weight = np.zeros((len(wins), width))
        for i, (cells, w) in enumerate(wins):
            index[i, : len(cells)] = [r * cols + c for r, c in cells]
            weight[i, : len(cells)] = w
        return index, weight


@dataclass(frozen=True)
class Density:
    """Probability that one sub-cell holds an instance, optionally given a cell variable.

    ``probability`` has shape ``(K_given,)`` (or ``(1,)`` when ``given`` is None).
    """

    probability: np.ndarray
    given: str | None = None


@dataclass(frozen=True)
class Plate:
    """A plate: ``cell`` (the location grid) or an instance plate inside a cell."""

    name: str
    description: str = ""
    inside: str | None = None
    density: Density | None = None

    @property
    def is_instance(self) -> bool:
        return self.inside is not None


@dataclass(frozen=True)
class Variable:
    """A discrete variable of the template.

    ``table`` holds P(variable | parents) with shape ``(K, K_parent_1, ..., K_parent_n)``;
    for a root variable it is the prior, shape ``(K,)``.
    """

    name: str
    states: tuple[str, ...]
    table: np.ndarray
    parents: tuple[str, ...] = ()
    role: str = "latent"
    plate: str = CELL
    description: str = ""
    state_descriptions: dict[str, str] = field(default_factory=dict)
    kernel: Kernel | None = None
    sensor: str | None = None

    @property
    def card(self) -> int:
        return len(self.states)


@dataclass(frozen=True)
class Sensor:
    """A sensor and the reading variables it produces."""

    name: str
    readings: tuple[str, ...]
    description: str = ""


@dataclass
class KnowledgeModel:
    """A compiled-ready domain: the template network and its plates, kernels and sensors.

    Variables are kept in a topological order (parents before children).
    """

    domain: Domain
    variables: dict[str, Variable]
    plates: dict[str, Plate]
    sensors: dict[str, Sensor] = field(default_factory=dict)
    source: str = ""

    # -- views ---------------------------------------------------------------------------
    def __repr__(self) -> str:
        plates = [p for p in self.plates if p != CELL]
        return (f"<KnowledgeModel {self.domain.name!r} v{self.domain.version}: {len(self.variables)} variables "
                f"(targets {', '.join(self.targets) or 'none'}), plates {', '.join(plates) or 'none'}, "
                f"{len(self.sensors)} sensor(s)>")

    def _repr_html_(self) -> str:
        """A table of the variables, for notebooks."""
        from html import escape

        def kernel(v: Variable) -> str:
            k = v.kernel
            return "" if k is None else escape(f"on {k.parent}, sigma {k.sigma:g}, radius {k.radius}")

        rows = "".join(
            f"<tr><td>{escape(v.name)}</td><td>{escape(v.role)}</td><td>{escape(v.plate)}</td>"
            f"<td>{escape(', '.join(v.states))}</td><td>{escape(', '.join(v.parents))}</td><td>{kernel(v)}</td></tr>"
            for v in self.variables.values())
        return (f"<p><b>{escape(self.domain.name)}</b> v{escape(str(self.domain.version))}</p><table>"
                "<tr><th>variable</th><th>role</th><th>plate</th><th>states</th><th>parents</th><th>kernel</th></tr>"
                f"{rows}</table>")

    @property
    def name(self) -> str:
        return self.domain.name

    @property
    def targets(self) -> list[str]:
        """Names of the target variables (the variables of scientific interest)."""
        return [v.name for v in self.variables.values() if v.role == "target"]

    @property
    def observables(self) -> list[str]:
        return [v.name for v in self.variables.values() if v.role == "observable"]

    @property
    def latents(self) -> list[str]:
        """Target and latent variables (everything not observable)."""
        return [v.name for v in self.variables.values() if v.role != "observable"]

    def on_plate(self, plate: str) -> list[str]:
        return [v.name for v in self.variables.values() if v.plate == plate]

    @property
    def instance_plates(self) -> list[str]:
        return [p.name for p in self.plates.values() if p.is_instance]

    @property
    def n_parameters(self) -> int:
        """Free parameters of the template: (K - 1) per parent configuration."""
        return sum((v.card - 1) * (v.table.size // v.card) for v in self.variables.values())

    @cached_property
    def children(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {n: [] for n in self.variables}
        for v in self.variables.values():
            for p in v.parents:
                out[p].append(v.name)
        return out

    @property
    def has_kernels(self) -> bool:
        return any(v.kernel is not None and v.kernel.radius > 0 for v in self.variables.values())

    def without_kernels(self) -> "KnowledgeModel":
        """The same domain with every spatial kernel removed (plain per-cell links)."""
        from dataclasses import replace

        return KnowledgeModel(
            self.domain,
            {n: replace(v, kernel=None) for n, v in self.variables.items()},
            dict(self.plates), dict(self.sensors), self.source,
        )

    # -- compilation ---------------------------------------------------------------------
    def template_network(self) -> "DiscreteBayesianNetwork":
        """The single-cell template as a pgmpy network (one copy of each instance plate)."""
        from .compiler import template_network

        return template_network(self)

    def tile(self, rows: int, cols: int) -> "TiledNetwork":
        """Tile the template over a ``rows`` x ``cols`` grid (instances are added later)."""
        from .compiler import TiledNetwork

        return TiledNetwork(self, rows, cols)

    def summary(self) -> str:
        """A short text description: variables, states, plates, parameters."""
        lines = [f"domain {self.domain.name} {self.domain.version}".rstrip()]
        if self.domain.description:
            lines.append(f"  {self.domain.description.strip().splitlines()[0]}")
        lines.append("plates: " + ", ".join(
            p.name + (f" (inside {p.inside}" + (", with density" if p.density else "") + ")"
                      if p.is_instance else "") for p in self.plates.values()))
        lines.append(f"variables: {len(self.variables)}  parameters: {self.n_parameters}")
        width = max(len(n) for n in self.variables)
        for v in self.variables.values():
            extra = ""
            if v.parents:
                extra += " <- " + ", ".join(v.parents)
            if v.kernel is not None:
                extra += f" [kernel on {v.kernel.parent}: sigma {v.kernel.sigma:g}, radius {v.kernel.radius}]"
            if v.sensor:
                extra += f" (read by {v.sensor})"
            lines.append(f"  {v.name:<{width}}  {v.role:<10} {v.plate:<6} "
                         f"{{{', '.join(v.states)}}}{extra}")
        return "\n".join(lines)
