"""Numerics of the online engine (docs/model.md section 8.5, "Numerics"; docs/engine.md).

- Evidence of probability zero raises ``InferenceError`` naming what was read, and leaves the
  belief exactly as it was (compared through ``Belief.to_arrays()``, the whole state).
- Thousands of consistent, individually unlikely readings neither raise nor drift from the
  exact posterior, computed here by hand in log space.
- Long random runs keep every array finite and every marginal normalised.
- ``copy()`` and ``trial()`` isolate changes.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import knowledge
from knowledge.errors import InferenceError
from knowledge.inference import Belief, entropy_bits

FEATURES = ("Z_colour", "Z_size", "Z_circularity")


def _state(b: Belief) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in b.to_arrays().items()}


def _assert_same_state(before: dict[str, np.ndarray], b: Belief) -> None:
    after = b.to_arrays()
    assert before.keys() == after.keys()
    for k in before:
        assert np.array_equal(before[k], after[k]), f"'{k}' changed"


def _perfect_colour(mars_text: str, kernels: bool = True) -> knowledge.KnowledgeModel:
    data = yaml.safe_load(mars_text)
    states = list(data["variables"]["F_colour"]["states"])
    data["sensors"]["camera"]["readings"]["Z_colour"]["cpt"] = {
        s: {t: 1.0 if s == t else 0.0 for t in states} for s in states}
    model = knowledge.loads(yaml.safe_dump(data, sort_keys=False))
    return model if kernels else model.without_kernels()


@pytest.fixture(scope="module")
def mars(mars_pack) -> knowledge.KnowledgeModel:
    return knowledge.load(mars_pack)


# -- evidence of probability zero ----------------------------------------------------------------
@pytest.mark.parametrize("kernels", [True, False], ids=["kernels", "forest"])
def test_a_contradicted_perfect_sensor_raises_and_changes_nothing(mars_text, kernels) -> None:
    model = _perfect_colour(mars_text, kernels)
    b = Belief(model, 3, 3)
    rock = b.add_instance("rock", (1, 2))
    b.add_instance("rock", (1, 1))
    b.update("Z_colour", (1, 2), "light", instance=rock)
    b.update("Z_size", (1, 1), "small", instance=0)
    b.update("U", (0, 0), "high")
    before = _state(b)
    with pytest.raises(InferenceError, match=r"Z_colour\[1,2,#0\]=dark") as info:
        b.update("Z_colour", (1, 2), "dark", instance=rock)
    assert "probability zero" in str(info.value)
    _assert_same_state(before, b)
    # a soft reading that puts no weight on the only possible colour is impossible too
    with pytest.raises(InferenceError, match=r"Z_colour\[1,2,#0\]"):
        b.update("Z_colour", (1, 2), np.array([0.5, 1.0, 0.0]), instance=rock)
    _assert_same_state(before, b)
    # and the belief still works: a consistent reading goes in (and on a forest, where the
    # rock's message does not depend on the neighbours, it adds nothing: the colour is known)
    dh = b.update("Z_colour", (1, 2), np.array([0.5, 1.0, 0.2]), instance=rock)
    assert np.isfinite(dh)
    if not kernels:
        assert dh == pytest.approx(0.0, abs=1e-12)


def test_contradicted_evidence_on_the_target_raises_and_changes_nothing(mars) -> None:
    b = Belief(mars, 2, 3)
    b.add_instance("rock", (1, 1))
    b.update("Z_colour", (1, 1), "dark", instance=0)
    b.update("L", (1, 1), "desert")
    before = _state(b)
    with pytest.raises(InferenceError, match=r"L\[1,1\]=crater"):
        b.update("L", (1, 1), "crater")
    _assert_same_state(before, b)
    with pytest.raises(InferenceError, match=r"L\[1,1\]"):
        b.update("L", (1, 1), np.array([0.0, 0.3, 0.7]))
    _assert_same_state(before, b)
    b.update("L", (1, 1), "desert")  # the same evidence again is possible
    assert b.marginal("L", (1, 1))[0] == 1.0


def test_update_many_stops_at_the_impossible_reading(mars_text) -> None:
    model = _perfect_colour(mars_text)
    b = Belief(model, 2, 2)
    for cell in ((0, 0), (0, 1), (1, 1)):
        b.add_instance("rock", cell)
    b.update("Z_colour", (0, 1), "light", instance=0)
    cells, values, inst = [(0, 0), (1, 1), (0, 1), (1, 1)], np.array([0, 1, 0, 2]), [0, 0, 0, 0]
    ref = b.copy()
    ref.update_many("Z_colour", cells[:2], values[:2], inst[:2])
    with pytest.raises(InferenceError, match=r"Z_colour\[0,1,#0\]=dark"):
        b.update_many("Z_colour", cells, values, inst)
    _assert_same_state(_state(ref), b)  # the two before it are in, nothing else


@pytest.mark.parametrize("readings", [{"U": "high", "Z_colour": "dark"}, {"L": "desert", "Z_colour": "dark"}],
                         ids=["uv-and-rock", "target-and-rock"])
def test_an_impossible_view_changes_nothing(mars_text, readings) -> None:
    model = _perfect_colour(mars_text)
    b = Belief(model, 2, 2)
    b.add_instance("rock", (0, 0))
    b.update("Z_colour", (0, 0), "light", instance=0)
    before = _state(b)
    with pytest.raises(InferenceError, match=r"Z_colour\[0,0,#0\]=dark"):
        b.update_view((0, 0), readings, instance=0)
    _assert_same_state(before, b)


ZERO_DENSITY = """
geoplan: 1
domain: {name: zero-density, version: "1"}
plates:
  rock:
    inside: cell
    density: {given: L, probability: {dry: 0.0, wet: 0.1, flooded: 0.3}}
variables:
  L: {role: target, states: [dry, wet, flooded], prior: [0.5, 0.3, 0.2]}
  R: {plate: rock, states: [a, b], parents: [L], cpt: [[0.8, 0.2], [0.4, 0.6], [0.1, 0.9]]}
sensors:
  probe:
    readings:
      Zl: {measures: L, states: [lo, hi], cpt: [[1.0, 0.0], [0.5, 0.5], [0.2, 0.8]]}
"""


def test_an_impossible_reading_of_the_target_changes_nothing() -> None:
    b = Belief(knowledge.loads(ZERO_DENSITY), 1, 2)
    b.update("L", (0, 0), "dry")
    before = _state(b)
    with pytest.raises(InferenceError, match=r"Zl\[0,0\]=hi"):
        b.update("Zl", (0, 0), "hi")
    _assert_same_state(before, b)


def _impossible_survey_belief() -> Belief:
    b = Belief(knowledge.loads(ZERO_DENSITY), 1, 2)
    b.update("L", (0, 0), "dry")  # where rocks cannot lie
    b.add_instance("rock", (0, 0))
    return b


def test_an_impossible_survey_names_the_plate_and_cell() -> None:
    b = _impossible_survey_belief()
    with pytest.raises(InferenceError, match=r"rock") as info:
        b.survey("rock", (0, 0), 10)
    assert "rock.count[0,0]" in str(info.value) or "(0, 0)" in str(info.value)


def test_an_impossible_survey_changes_nothing() -> None:
    b = _impossible_survey_belief()
    before = _state(b)
    with pytest.raises(InferenceError):
        b.survey("rock", (0, 0), 10)
    _assert_same_state(before, b)


def test_an_impossible_survey_raises() -> None:
    """The part of the contract that holds today: the survey is refused, the marginals stay."""
    b = _impossible_survey_belief()
    marg = b.marg.copy()
    with pytest.raises(InferenceError, match="probability zero"):
        b.survey("rock", (0, 0), 10)
    assert np.array_equal(b.marg, marg)


# -- long runs of unlikely readings, against a log-space reference ---------------------------------
def _lse(a: np.ndarray, axis: int | None = None) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    out = m + np.log(np.sum(np.exp(a - m), axis=axis, keepdims=True))
    return np.squeeze(out, axis=axis) if axis is not None else out.reshape(())


def _norm(log: np.ndarray) -> np.ndarray:
    return np.exp(log - _lse(log))


def _exact_rock_and_uv(model, feature_liks: dict[str, np.ndarray], uv_lik: np.ndarray) -> dict[str, np.ndarray]:
    """Exact posteriors of L, B, R and the F's of one cell holding one rock, without kernels.

    ``feature_liks[Z]`` is log P(readings of Z | F = x) over x; ``uv_lik`` log P(U readings | B).
    """
    v = model.variables
    log = {n: np.log(v[n].table) for n in ("L", "B", "R", "F_colour", "F_size", "F_circularity")}
    f_of = {"Z_colour": "F_colour", "Z_size": "F_size", "Z_circularity": "F_circularity"}
    # upward: m_F(r) = log sum_x P(x | r) lambda_F(x)
    up = {z: _lse(log[f_of[z]] + feature_liks[z][:, None], axis=0) for z in FEATURES}  # over r
    g_r = sum(up.values(), np.zeros_like(up[FEATURES[0]]))  # an array from the start (mypy)
    h_rock = _lse(log["R"] + g_r[:, None], axis=0)  # over l
    h_b = _lse(log["B"] + uv_lik[:, None], axis=0)
    out = {"L": _norm(log["L"] + h_rock + h_b)}
    pi_r = _lse(log["R"] + (log["L"] + h_b)[None, :], axis=1)  # over r
    out["R"] = _norm(pi_r + g_r)
    out["B"] = _norm(uv_lik + _lse(log["B"] + (log["L"] + h_rock)[None, :], axis=1))
    for z in FEATURES:
        others = pi_r + sum(up[w] for w in FEATURES if w != z)
        out[f_of[z]] = _norm(feature_liks[z] + _lse(log[f_of[z]] + others[None, :], axis=1))
    return out


def test_thousands_of_unlikely_readings_match_the_log_space_posterior(mars) -> None:
    model = mars.without_kernels()
    rng = np.random.default_rng(5000)
    b = Belief(model, 1, 2)
    b.add_instance("rock", (0, 0))
    n = 5000
    log_z = {z: np.log(model.variables[z].table) for z in (*FEATURES, "U")}  # [v, x]
    # colour: dark and light equally often (their likelihoods tie; grey falls far behind);
    # size: mostly medium; UV: low and high equally often; circularity: soft, nearly flat, tiny
    colour = rng.permutation(np.repeat([0, 2], n // 2))
    size = rng.choice(3, size=n, p=[0.2, 0.6, 0.2])
    uv = rng.permutation(np.repeat([0, 2], n // 2))
    circ = 1e-3 * (1.0 + 0.02 * rng.random((n, 3)))
    # the first 500 readings of each kind one call at a time, the rest in batches
    for k in range(500):
        b.update("Z_colour", (0, 0), int(colour[k]), instance=0)
        b.update("U", (0, 0), int(uv[k]))
        b.update("Z_size", (0, 0), int(size[k]), instance=0)
        b.update("Z_circularity", (0, 0), circ[k], instance=0)
    rest = [(0, 0)] * (n - 500)
    b.update_many("Z_colour", rest, colour[500:], [0] * (n - 500))
    b.update_many("U", rest, uv[500:])
    b.update_many("Z_size", rest, size[500:], [0] * (n - 500))
    b.update_many("Z_circularity", rest, circ[500:], [0] * (n - 500))
    feature_liks = {
        "Z_colour": log_z["Z_colour"][colour].sum(axis=0),
        "Z_size": log_z["Z_size"][size].sum(axis=0),
        "Z_circularity": np.log(circ @ model.variables["Z_circularity"].table).sum(axis=0),
    }
    uv_lik = log_z["U"][uv].sum(axis=0)
    assert feature_liks["Z_colour"].max() < -5000  # the raw product would underflow to 0
    exact = _exact_rock_and_uv(model, feature_liks, uv_lik)
    # the posteriors are not degenerate: the test looks at real probabilities
    assert 0.05 < exact["B"][0] < 0.95 and 0.05 < exact["F_colour"][0] < 0.95
    assert np.abs(b.marginal("L", (0, 0)) - exact["L"]).max() <= 1e-9
    assert np.abs(b.marginal("B", (0, 0)) - exact["B"]).max() <= 1e-9
    for var in ("R", "F_colour", "F_size", "F_circularity"):
        assert np.abs(b.marginal(var, (0, 0), 0) - exact[var]).max() <= 1e-9, var
    assert np.abs(b.marginal("L", (0, 1)) - model.variables["L"].table).max() <= 1e-12
    assert b.refine(tol=1e-12).converged
    assert np.abs(b.marginal("L", (0, 0)) - exact["L"]).max() <= 1e-9


def test_thousands_of_readings_of_the_target_itself(mars) -> None:
    """A bare reading of the target: one unit copy per reading, 5000 copies."""
    text = """
geoplan: 1
domain: {name: bare, version: "1"}
variables:
  L: {role: target, states: [a, b, c], prior: [0.2, 0.5, 0.3]}
sensors:
  probe:
    readings:
      Z: {measures: L, states: [lo, hi], cpt: [[0.01, 0.99], [0.02, 0.98], [0.015, 0.985]]}
"""
    model = knowledge.loads(text)
    b = Belief(model, 1, 1)
    z = np.zeros(5000, dtype=np.int64)  # 'lo', the unlikely reading, 5000 times
    b.update_many("Z", [(0, 0)] * 5000, z)
    log_post = np.log(model.variables["L"].table) + 5000 * np.log(model.variables["Z"].table[0])
    assert np.abs(b.marginal("L", (0, 0)) - _norm(log_post)).max() <= 1e-9
    assert b.n_copies == 5000


# -- long random runs ------------------------------------------------------------------------------
def _check_finite_and_normalised(b: Belief) -> None:
    n = b.n_copies
    for name, arr in (("marg", b.marg), ("ev", b.ev), ("ent", b.ent), ("msg", b.msg[:n]), ("lam", b.lam[:n]),
                      ("gst", b.gst[:n])):
        assert np.all(np.isfinite(arr)), f"{name} holds NaN or inf"
    assert np.all(b.marg >= 0.0)
    assert np.abs(b.marg.sum(axis=1) - 1.0).max() <= 1e-9
    assert np.abs(b.ent - entropy_bits(b.marg)).max() <= 1e-9


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), p_soft=st.sampled_from([0.0, 0.3, 1.0]),
       p_zero=st.sampled_from([0.0, 0.3]), kernels=st.booleans())
def test_a_hundred_thousand_random_updates_stay_finite_and_normalised(mars, seed, p_soft, p_zero, kernels) -> None:
    model = mars if kernels else mars.without_kernels()
    rng = np.random.default_rng(seed)
    size = 5
    b = Belief(model, size, size)
    cells = [(r, c) for r in range(size) for c in range(size)]
    rocks = {cell: b.add_instances("rock", cell, int(rng.integers(0, 4))) for cell in cells}
    with_rocks = [cell for cell in cells if rocks[cell]]
    total, chunk = 0, 2000
    while total < 100_000:
        var = ("Z_colour", "Z_size", "Z_circularity", "U")[int(rng.integers(4))]
        if var == "U" or not with_rocks:
            var, where, inst = "U", [cells[i] for i in rng.integers(len(cells), size=chunk)], None
        else:
            where = [with_rocks[i] for i in rng.integers(len(with_rocks), size=chunk)]
            inst = [int(rng.integers(len(rocks[c]))) for c in where]
        values: np.ndarray
        if rng.random() < p_soft:
            values = rng.random((chunk, 3))
            values[rng.random((chunk, 3)) < p_zero] = 0.0
            values[np.arange(chunk), rng.integers(3, size=chunk)] += 0.01  # never all zero
        else:
            values = rng.integers(3, size=chunk)
        h0 = b.entropy()
        dh = b.update_many(var, where, values, inst)
        assert np.isfinite(dh) and dh == pytest.approx(b.entropy() - h0, abs=1e-9)
        total += chunk
        _check_finite_and_normalised(b)
        # now and then hard evidence on a target: possible, or refused without a trace
        cell = cells[int(rng.integers(len(cells)))]
        before = _state(b)
        try:
            b.update("L", cell, int(rng.integers(3)))
        except InferenceError:
            _assert_same_state(before, b)
    for cell in with_rocks[:5]:
        for var in ("R", "F_colour"):
            m = b.marginal(var, cell, 0)
            assert np.all(np.isfinite(m)) and abs(m.sum() - 1.0) <= 1e-9
    res = b.refine(tol=1e-8, max_iter=100)
    assert np.isfinite(res.max_change)
    _check_finite_and_normalised(b)


# -- copies and trials -------------------------------------------------------------------------------
def _busy_belief(model) -> Belief:
    b = Belief(model, 3, 3, capacity=2)
    for cell in ((0, 0), (1, 1), (2, 1)):
        r = b.add_instance("rock", cell)
        b.update_view(cell, {"Z_colour": "light", "Z_size": np.array([0.2, 1.0, 0.4])}, instance=r)
    b.update("U", (1, 1), "high")
    return b


def test_a_copy_is_independent(mars) -> None:
    b = _busy_belief(mars)
    original = _state(b)
    marginals = (b.target_marginals(), b.marginal("R", (1, 1), 0), b.marginal("B", (1, 1)))
    c = b.copy()
    _assert_same_state(original, c)  # an exact copy
    for k in range(20):  # grow the copy past its capacity, update, survey, refine
        c.add_instance("rock", (k % 3, 2))
    c.update("Z_colour", (1, 1), "dark", instance=0)
    c.update_many("U", [(0, 0), (2, 2)], np.array([0, 2]))
    c.update("L", (2, 2), "crater")
    c.survey("rock", (0, 2), 50)
    c.refine()
    _assert_same_state(original, b)
    assert np.array_equal(b.target_marginals(), marginals[0])
    assert np.array_equal(b.marginal("R", (1, 1), 0), marginals[1])
    assert np.array_equal(b.marginal("B", (1, 1)), marginals[2])
    # and the other way round
    copied = _state(c)
    b.update("Z_size", (2, 1), "large", instance=0)
    b.add_instance("rock", (0, 0))
    _assert_same_state(copied, c)


def test_a_trial_undoes_everything(mars) -> None:
    b = _busy_belief(mars)
    before = _state(b)
    with b.trial():
        r = b.add_instance("rock", (2, 2))
        b.update_view((2, 2), {"Z_colour": "dark", "Z_circularity": "angular"}, instance=r)
        b.update("Z_size", (1, 1), "small", instance=0)
        b.update_many("U", [(0, 0), (0, 1), (1, 1)], np.array([2, 2, 0]))
        b.update("L", (0, 2), "riverbed")
        b.survey("rock", (2, 2), 400)
        with pytest.raises(InferenceError):
            b.update("L", (0, 2), "desert")
        assert b.entropy() != pytest.approx(float(before["ent"].sum()))
    _assert_same_state(before, b)
