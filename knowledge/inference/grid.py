"""What both belief engines share: the grid, cell checks, the joint entropy of the targets, and
why an engine refuses a model."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

from ..errors import InferenceError, KnowledgeError

if TYPE_CHECKING:  # pragma: no cover
    from ..language import KnowledgeModel

__all__ = ["GridViews"]

Cell = tuple[int, int]


class GridViews:
    """Views of a belief over a ``rows`` x ``cols`` grid; the engine supplies ``plan`` (with
    ``rows`` and ``cols``), ``ent`` (entropy of the targets per cell, bits), ``_instances``
    (per (plate, cell), the instances it holds) and ``add_instance``."""

    plan: Any
    ent: Any
    model: Any
    _instances: dict[tuple[str, Cell], Any]
    _surveys: dict[tuple[str, Cell], Any]
    _rated: dict[tuple[str, Cell], Any]

    @property
    def rows(self) -> int:
        return int(self.plan.rows)

    @property
    def cols(self) -> int:
        return int(self.plan.cols)

    def marginals(self, target: str | None = None) -> Any:
        """The marginals of a target (default: the first) as a pandas DataFrame: one row per
        cell (index ``row``, ``col``), one column per state name."""
        import pandas as pd

        name = target or self.targets[0]
        m = self.marginals_flat(name)
        index = pd.MultiIndex.from_product([range(self.rows), range(self.cols)], names=["row", "col"])
        return pd.DataFrame(m, index=index, columns=pd.Index(list(self.model.variables[name].states), name=name))

    def entropy(self) -> float:
        """Joint entropy of the targets in bits (the sum of the marginal entropies)."""
        return float(self.ent.sum())

    def n_instances(self, plate: str, cell: Cell) -> int:
        """How many instances of ``plate`` the belief holds in ``cell``."""
        return len(self._instances.get((plate, self._cell(cell)), []))

    def instances(self, plate: str) -> list[tuple[Cell, int]]:
        """Every instance of ``plate`` the belief holds, as ``(cell, index)`` pairs: cells in
        row-major order, each cell's instances in the order they were added (the ``instance``
        argument of the updates; e.g. the members of :meth:`Belief.instance_handles`)."""
        if plate not in self.model.instance_plates:
            raise KnowledgeError(f"'{plate}' is not an instance plate of '{self.model.name}'")
        cells = sorted(cell for (p, cell) in self._instances if p == plate)
        return [(cell, i) for cell in cells for i in range(len(self._instances[(plate, cell)]))]

    def add_instances(self, plate: str, cell: Cell, n: int) -> list[int]:
        """Add ``n`` instances of ``plate`` to ``cell``; return their indices."""
        return [self.add_instance(plate, cell) for _ in range(int(n))]

    def add_instance(self, plate: str, cell: Cell) -> int:  # pragma: no cover - each engine has its own
        raise NotImplementedError

    @property
    def targets(self) -> list[str]:  # pragma: no cover - each engine has its own
        raise NotImplementedError

    def marginals_flat(self, target: str | None = None) -> Any:  # pragma: no cover - each engine has its own
        raise NotImplementedError

    def sample_detections(self, plate: str, cells: Any, subcells: Any, rng: Any, detection: float = 1.0,
                          false_detection: float = 0.0) -> tuple[Any, Any]:
        """How many of the ``subcells`` new searched sub-cells of each of ``cells`` show a real
        instance and how many show clutter, for a sensor of these rates (docs/model.md section
        10.3): the density's condition drawn from the belief per cell, then each sub-cell shows
        a real instance with probability rho d, clutter with (1 - rho) f."""
        d, f = check_rates(detection, false_detection)
        rho = self._draw_density(plate, cells, rng)
        return sample_detections(rho, subcells, d, f, rng)

    def _draw_density(self, plate: str, cells: Any, rng: Any) -> Any:  # pragma: no cover - each engine has its own
        raise NotImplementedError

    def instance_count_posterior(self, plate: str, cell: Cell) -> Any:
        """P(N = n | the evidence), n = 0..searched: how many instances of ``plate`` the searched
        sub-cells of ``cell`` hold (docs/model.md section 10.3).  Given the state l of the
        density's condition, each detection is a real instance with its own posterior
        probability (1 for a sensor without clutter) and each searched sub-cell without a
        detection holds a missed instance with probability rho_l (1 - d) / (1 - q_l); the
        count is their sum, mixed over the belief of l.  Exact where the belief is (no
        kernels); only for plates whose instances have no kernel parent."""
        from math import comb

        import numpy as np

        cell = self._cell(cell)
        n_all, k_all = self._surveys.get((plate, cell), (0, 0))
        weights, rho = self._count_condition(plate, cell)
        real = self._detection_reality(plate, cell)  # (detections, states): P(real | l, readings)
        certain = k_all - real.shape[0]  # detections by sensors without clutter: real instances
        rated = {(e[0], e[1]): (e[2], e[3]) for e in self._rated.get((plate, cell), ())}
        out = np.zeros(n_all + 1)
        for l, b in enumerate(weights):
            if b == 0.0:
                continue
            dist = np.zeros(certain + 1)
            dist[certain] = 1.0
            for j in range(real.shape[0]):
                pj = float(real[j, l])
                dist = np.convolve(dist, [1.0 - pj, pj])
            for (d, f), (n, k) in rated.items():
                q = rho[l] * d + (1.0 - rho[l]) * f
                miss = rho[l] * (1.0 - d) / (1.0 - q) if q < 1.0 else 0.0
                dist = np.convolve(dist, [comb(n - k, i) * miss ** i * (1 - miss) ** (n - k - i)
                                          for i in range(n - k + 1)])
            out[: len(dist)] += b * dist[: n_all + 1]
        return out / out.sum()

    def _count_condition(self, plate: str, cell: Cell) -> tuple[Any, Any]:  # pragma: no cover - per engine
        raise NotImplementedError

    def _detection_reality(self, plate: str, cell: Cell) -> Any:  # pragma: no cover - per engine
        raise NotImplementedError

    def _cell(self, cell: Cell) -> Cell:
        r, c = int(cell[0]), int(cell[1])
        if not (0 <= r < self.rows and 0 <= c < self.cols):
            raise InferenceError(f"cell (row {r}, col {c}) is outside the {self.rows} x {self.cols} grid")
        return r, c

    def _flat(self, cell: Cell) -> int:
        r, c = self._cell(cell)
        return r * self.cols + c

    def _survey_counts(self, plate: str, cell: Cell, subcells: int, found: int | None) -> tuple[Cell, int, int, int]:
        """Check a survey (docs/model.md section 6): (cell, sub-cells searched before, instances
        found before, instances found now; by default those added since the last survey)."""
        cell = self._cell(cell)
        if plate not in self.model.instance_plates:
            raise KnowledgeError(f"'{plate}' is not an instance plate of '{self.model.name}'")
        n, k = self._surveys.get((plate, cell), (0, 0))
        if found is None:
            found = self.n_instances(plate, cell) - k
        if subcells < 0 or found < 0 or found > subcells:
            raise InferenceError(f"{found} instances of '{plate}' cannot be found in {subcells} searched "
                                 f"sub-cells of cell {cell}")
        return cell, n, k, int(found)


# -- imperfect detection (docs/model.md section 10.3) ------------------------------------------
def check_rates(detection: float, false_detection: float) -> tuple[float, float]:
    """The detection rate d and false-detection rate f of a survey, checked: 0 < d <= 1,
    0 <= f < d (a detection must be likelier on an instance than on empty ground)."""
    d, f = float(detection), float(false_detection)
    if not (0.0 < d <= 1.0) or not (0.0 <= f < 1.0) or not f < d:
        raise InferenceError(f"detection {d:g} and false detection {f:g} are not a detection model: they need "
                             "0 < detection <= 1 and 0 <= false detection < detection")
    return d, f


def detection_probability(rho: Any, detection: float, false_detection: float) -> Any:
    """P(a searched sub-cell shows a detection) = rho d + (1 - rho) f; rho itself when d = 1, f = 0."""
    if detection == 1.0 and false_detection == 0.0:
        return rho
    return rho * detection + (1.0 - rho) * false_detection


def survey_log_likelihood(rho: Any, n: int, k: int, detection: float = 1.0, false_detection: float = 0.0) -> Any:
    """log P(k detections in n searched sub-cells | the density rho of each state), per state:
    k log q + (n - k) log(1 - q) with q = rho d + (1 - rho) f (-inf where impossible)."""
    import numpy as np

    q = detection_probability(np.asarray(rho, dtype=float), detection, false_detection)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(k > 0, k * np.log(q), 0.0) + np.where(n - k > 0, (n - k) * np.log1p(-q), 0.0)


def real_weight(rho: Any, detection: float, false_detection: float) -> Any:
    """P(a detection is a real instance | rho) = rho d / (rho d + (1 - rho) f)."""
    import numpy as np

    rho = np.asarray(rho, dtype=float)
    q = rho * detection + (1.0 - rho) * false_detection
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q > 0, rho * detection / np.where(q > 0, q, 1.0), 1.0)


def sample_detections(rho: Any, subcells: Any, detection: float, false_detection: float, rng: Any) -> tuple[Any, Any]:
    """Per cell, how many of ``subcells`` new searched sub-cells show a real instance (rho d each)
    and how many show clutter ((1 - rho) f each): one multinomial draw per cell, as two binomials."""
    import numpy as np

    rho = np.asarray(rho, dtype=float)
    n = np.asarray(subcells, dtype=np.int64)
    real = rng.binomial(n, rho * detection)
    rest = 1.0 - rho * detection
    pc = np.where(rest > 0, (1.0 - rho) * false_detection / np.where(rest > 0, rest, 1.0), 0.0)
    clutter = rng.binomial(n - real, np.clip(pc, 0.0, 1.0)) if false_detection > 0 else np.zeros_like(real)
    return real, clutter


def compile_refusal(compile: Callable[[KnowledgeModel, int, int], object], model: KnowledgeModel) -> str | None:
    """Why an engine's ``compile(model, 1, 1)`` refuses ``model`` (its :class:`KnowledgeError`'s
    message; None when it compiles): what each engine's ``unsupported_reason`` says."""
    try:
        compile(model, 1, 1)
    except KnowledgeError as exc:
        return str(exc)
    return None
