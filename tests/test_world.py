"""Ground-truth worlds (geoplan.world): determinism, homogeneous regions, rock density and
the conditional frequencies of the network, checked against the CPTs of the Mars pack.

The statistical checks use fixed seeds, so they are reproducible; their bounds are
chi-square quantiles at 1e-4 (or 5 standard deviations), which a correct sampler passes
for all but a negligible share of seeds, while the mistakes they guard against (ignoring
the kernel, the wrong CPT axis, a density off by a factor) miss them by far.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import chi2

import knowledge
from geoplan.world import World, generate_world

ROWS = COLS = 40


@pytest.fixture(scope="module")
def mars(mars_pack: Path) -> knowledge.KnowledgeModel:
    return knowledge.load(mars_pack)


@pytest.fixture(scope="module")
def mars_yaml(mars_pack: Path) -> dict:
    """The Mars knowledge file as plain YAML: the reference numbers, read without the loader."""
    return yaml.safe_load((mars_pack / "knowledge.yaml").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def worlds(mars: knowledge.KnowledgeModel) -> list[World]:
    """Two Mars worlds as in the mission: 40 x 40 cells, 20 x 20 sub-cells each, 8 x 8 regions."""
    return [generate_world(mars, ROWS, COLS, 20, np.random.default_rng(seed), (8, 8)) for seed in (11, 12)]


def cpt(spec: dict, states: list[str]) -> np.ndarray:
    """cpt[child state, parent state] from the keyed form ``{parent: {child: p}}``."""
    parents = list(spec)
    return np.array([[spec[p][s] for p in parents] for s in states])


def states_of(spec: dict) -> list[str]:
    s = spec["states"]
    return list(s) if isinstance(s, dict) else list(s)


def chi_square_ok(observed: np.ndarray, expected_p: np.ndarray, alpha: float = 1e-4) -> tuple[bool, float, float]:
    n = observed.sum()
    exp = n * expected_p / expected_p.sum()
    stat = float(((observed - exp) ** 2 / exp).sum())
    crit = float(chi2.ppf(1 - alpha, len(observed) - 1))
    return stat <= crit, stat, crit


def kernel_weights(sigma: float, radius: int, r: int, c: int) -> dict[tuple[int, int], float]:
    """docs/model.md section 5, written out: Gaussian in the Euclidean distance, clipped window."""
    w = {}
    for rr in range(r - radius, r + radius + 1):
        for cc in range(c - radius, c + radius + 1):
            if 0 <= rr < ROWS and 0 <= cc < COLS:
                w[(rr, cc)] = np.exp(-((rr - r) ** 2 + (cc - c) ** 2) / (2 * sigma**2))
    total = sum(w.values())
    return {k: v / total for k, v in w.items()}


# -- determinism ---------------------------------------------------------------------------
def _same(a: World, b: World) -> bool:
    if a.cells.keys() != b.cells.keys() or a.instances.keys() != b.instances.keys():
        return False
    if any(not np.array_equal(a.cells[k], b.cells[k]) for k in a.cells):
        return False
    for plate, ta in a.instances.items():
        tb = b.instances[plate]
        if not (np.array_equal(ta.pos, tb.pos) and np.array_equal(ta.at, tb.at)):
            return False
        if any(not np.array_equal(ta.values[v], tb.values[v]) for v in ta.values):
            return False
    return True


def test_same_seed_same_world(mars: knowledge.KnowledgeModel) -> None:
    a = generate_world(mars, 12, 10, 5, np.random.default_rng(3), (4, 4))
    b = generate_world(mars, 12, 10, 5, np.random.default_rng(3), (4, 4))
    c = generate_world(mars, 12, 10, 5, np.random.default_rng(4), (4, 4))
    assert _same(a, b)
    assert not _same(a, c)


def test_world_contents(mars: knowledge.KnowledgeModel) -> None:
    w = generate_world(mars, 6, 7, 4, np.random.default_rng(0), (3, 3))
    # the cell variables with something below them; readings are drawn by the sensors
    assert set(w.cells) == {"L", "B"}
    assert set(w.instances) == {"rock"}
    assert set(w.instances["rock"].values) == {"R", "F_circularity", "F_size", "F_colour"}
    for name, grid in w.cells.items():
        assert grid.shape == (6, 7) and grid.min() >= 0 and grid.max() < mars.variables[name].card
    assert np.array_equal(w.truth("L"), w.cells["L"])
    t = w.instances["rock"]
    n = len(t.pos)
    assert n > 0 and t.pos.shape == (n, 2) and t.cell.shape == (n, 2)
    assert np.array_equal(t.cell, t.pos[:, ::-1] // 4)  # cell = (sy // subgrid, sx // subgrid)
    assert t.at.shape == (6 * 4, 7 * 4)
    assert np.array_equal(t.at[t.pos[:, 1], t.pos[:, 0]], np.arange(n))
    assert (t.at >= 0).sum() == n
    for v, vals in t.values.items():
        assert vals.shape == (n,) and vals.min() >= 0 and vals.max() < mars.variables[v].card


# -- regions -------------------------------------------------------------------------------
def test_regions_are_homogeneous_8x8_blocks(worlds: list[World]) -> None:
    for w in worlds:
        L = w.truth("L")
        blocks = L.reshape(5, 8, 5, 8)
        assert (blocks == blocks[:, :1, :, :1]).all()
    # and not one class everywhere
    assert len({int(x) for w in worlds for x in np.unique(w.truth("L"))}) == 3


def test_regions_clip_at_the_border(mars: knowledge.KnowledgeModel) -> None:
    # 10 x 10 cells in 4 x 4 regions: blocks of rows 0-3, 4-7 and 8-9 (and the same for columns)
    w = generate_world(mars, 10, 10, 1, np.random.default_rng(5), (4, 4))
    L = w.truth("L")
    for r0, r1 in ((0, 4), (4, 8), (8, 10)):
        for c0, c1 in ((0, 4), (4, 8), (8, 10)):
            assert len(np.unique(L[r0:r1, c0:c1])) == 1


def test_region_classes_follow_the_prior(mars: knowledge.KnowledgeModel, mars_yaml: dict) -> None:
    prior = np.array(list(mars_yaml["variables"]["L"]["prior"].values()))
    counts = np.zeros(3)
    for seed in range(8):  # 100 regions of 4 x 4 cells per world
        w = generate_world(mars, ROWS, COLS, 1, np.random.default_rng(100 + seed), (4, 4))
        classes = w.truth("L")[::4, ::4]
        counts += np.bincount(classes.ravel(), minlength=3)
    assert counts.sum() == 800
    ok, stat, crit = chi_square_ok(counts, prior)
    assert ok, (counts, stat, crit)


def test_without_regions_the_target_is_drawn_cell_by_cell(mars: knowledge.KnowledgeModel, mars_yaml: dict) -> None:
    w = generate_world(mars, ROWS, COLS, 1, np.random.default_rng(8), None)
    L = w.truth("L")
    prior = np.array(list(mars_yaml["variables"]["L"]["prior"].values()))
    ok, stat, crit = chi_square_ok(np.bincount(L.ravel(), minlength=3).astype(float), prior)
    assert ok, (stat, crit)
    # cell by cell, neighbours differ often: with 8 x 8 blocks at most 1/8 of them would
    assert (L[:, 1:] != L[:, :-1]).mean() > 0.5


# -- rocks ---------------------------------------------------------------------------------
def test_rock_density(worlds: list[World], mars_yaml: dict) -> None:
    p = mars_yaml["plates"]["rock"]["density"]["probability"]
    assert p == 0.005  # the pack's README: 2 rocks per cell
    n_sub = ROWS * COLS * 20 * 20
    per_cell_mean, per_cell_sd = 400 * p, np.sqrt(400 * p * (1 - p))
    for w in worlds:
        n = len(w.instances["rock"].pos)
        # Binomial(n_sub, p): with p = 0.005, 2 rocks per cell on average
        mean, sd = n_sub * p, np.sqrt(n_sub * p * (1 - p))
        assert abs(n - mean) <= 5 * sd, n
        assert abs(n / (ROWS * COLS) - per_cell_mean) < 0.25
    # the density does not depend on L: rocks per cell are alike in every class
    w = worlds[0]
    per_cell = np.zeros((ROWS, COLS))
    np.add.at(per_cell, (w.instances["rock"].cell[:, 0], w.instances["rock"].cell[:, 1]), 1)
    for l in range(3):
        cells = per_cell[w.truth("L") == l]
        if cells.size >= 64:
            assert abs(cells.mean() - per_cell_mean) <= 5 * per_cell_sd / np.sqrt(cells.size)


def _homogeneous_window(L: np.ndarray, r: int, c: int) -> bool:
    win = L[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
    return bool((win == L[r, c]).all())


def test_rock_class_given_L_in_homogeneous_windows(worlds: list[World], mars_yaml: dict) -> None:
    # where the whole kernel window holds one class, the mixture is P(R | L) itself
    r_spec = mars_yaml["variables"]["R"]
    table = cpt(r_spec["cpt"], states_of(r_spec))  # (R, L)
    counts = np.zeros((3, 3))  # [L, R]
    for w in worlds:
        L, t = w.truth("L"), w.instances["rock"]
        homog = np.array([[_homogeneous_window(L, r, c) for c in range(COLS)] for r in range(ROWS)])
        keep = homog[t.cell[:, 0], t.cell[:, 1]]
        np.add.at(counts, (L[t.cell[keep, 0], t.cell[keep, 1]], t.values["R"][keep]), 1)
    for l in range(3):
        assert counts[l].sum() > 500
        ok, stat, crit = chi_square_ok(counts[l], table[:, l])
        assert ok, (l, counts[l], table[:, l], stat, crit)


def test_rock_class_at_region_borders_follows_the_kernel_mixture(worlds: list[World], mars_yaml: dict) -> None:
    r_spec = mars_yaml["variables"]["R"]
    table = cpt(r_spec["cpt"], states_of(r_spec))
    sigma, radius = r_spec["kernel"]["sigma"], r_spec["kernel"]["radius"]
    for own in range(3):
        observed, expected = np.zeros(3), np.zeros(3)
        for w in worlds:
            L, t = w.truth("L"), w.instances["rock"]
            weights = {}
            for (r, c), x in zip(map(tuple, t.cell), t.values["R"]):
                if L[r, c] != own or _homogeneous_window(L, r, c):
                    continue
                if (r, c) not in weights:
                    ws = kernel_weights(sigma, radius, r, c)
                    weights[(r, c)] = sum(wt * table[:, L[cell]] for cell, wt in ws.items())
                observed[x] += 1
                expected += weights[(r, c)]
        assert observed.sum() > 300
        ok, stat, crit = chi_square_ok(observed, expected)
        assert ok, (own, observed, expected, stat, crit)
        # the border rocks are measurably unlike P(R | own class) alone
        plain = observed.sum() * table[:, own]
        assert np.abs(expected - plain).max() > 0.04 * observed.sum()


def test_uv_material_given_L(worlds: list[World], mars_yaml: dict) -> None:
    b_spec = mars_yaml["variables"]["B"]
    table = cpt(b_spec["cpt"], states_of(b_spec))
    counts = np.zeros((3, 3))
    for w in worlds:
        L, B = w.truth("L"), w.truth("B")
        for r in range(ROWS):
            for c in range(COLS):
                if _homogeneous_window(L, r, c):
                    counts[L[r, c], B[r, c]] += 1
    for l in range(3):
        assert counts[l].sum() > 100
        ok, stat, crit = chi_square_ok(counts[l], table[:, l])
        assert ok, (l, counts[l], stat, crit)


@pytest.mark.parametrize("feature", ["F_circularity", "F_size", "F_colour"])
def test_rock_features_given_class(worlds: list[World], mars_yaml: dict, feature: str) -> None:
    spec = mars_yaml["variables"][feature]
    table = cpt(spec["cpt"], states_of(spec))  # (F, R)
    counts = np.zeros((3, 3))
    for w in worlds:
        t = w.instances["rock"]
        np.add.at(counts, (t.values["R"], t.values[feature]), 1)
    for r in range(3):
        ok, stat, crit = chi_square_ok(counts[r], table[:, r])
        assert ok, (feature, r, counts[r], stat, crit)


def test_density_given_the_target(mars_yaml: dict) -> None:
    # a pack whose density depends on L: the rock count per cell follows p(L) * subgrid^2
    data = {**mars_yaml, "plates": {"rock": {"inside": "cell", "density": {
        "given": "L", "probability": {"desert": 0.002, "riverbed": 0.02, "crater": 0.05}}}}}
    model = knowledge.loads(yaml.safe_dump(data, sort_keys=False))
    w = generate_world(model, 20, 20, 10, np.random.default_rng(1), (5, 5))
    t = w.instances["rock"]
    per_cell = np.zeros((20, 20))
    np.add.at(per_cell, (t.cell[:, 0], t.cell[:, 1]), 1)
    L = w.truth("L")
    for l, p in enumerate((0.002, 0.02, 0.05)):
        cells = per_cell[L == l]
        if cells.size:
            mean, sd = 100 * p, np.sqrt(100 * p * (1 - p))
            assert abs(cells.mean() - mean) <= 5 * sd / np.sqrt(cells.size), (l, cells.mean())
