"""Entropy, information gain and accuracy (docs/model.md sections 8.1 and 11), against values worked out by
hand, and the entropy bookkeeping of the online engine."""

from __future__ import annotations

import math

import numpy as np
import pytest

import knowledge
from knowledge.inference import Belief, accuracy_score, entropy_bits, information_gain, joint_entropy
from knowledge.inference import kernels as K


# -- the functions ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("p", "bits"), [
    ([0.5, 0.5], 1.0),
    ([1.0, 0.0], 0.0),
    ([0.0, 1.0, 0.0], 0.0),
    ([0.25, 0.25, 0.25, 0.25], 2.0),
    ([1 / 3, 1 / 3, 1 / 3], math.log2(3)),
    ([0.25, 0.75], 0.25 * 2 + 0.75 * (2 - math.log2(3))),        # 0.811278...
    ([0.5, 0.25, 0.25], 1.5),
    ([0.125, 0.125, 0.25, 0.5], 0.125 * 3 * 2 + 0.25 * 2 + 0.5),  # 1.75
])
def test_entropy_bits_by_hand(p, bits) -> None:
    assert float(entropy_bits(np.array(p))) == pytest.approx(bits, abs=1e-15)
    assert float(K.entropy_bits(np.array(p))) == pytest.approx(bits, abs=1e-15)


def test_entropy_bits_works_on_the_last_axis_and_ignores_zeros() -> None:
    p = np.array([[[0.5, 0.5, 0.0], [1.0, 0.0, 0.0]], [[0.5, 0.25, 0.25], [0.0, 0.0, 1.0]]])
    with np.errstate(all="raise"):  # 0 log 0 must not produce a warning, a NaN or an inf
        h = entropy_bits(p)
    assert h.shape == (2, 2)
    assert np.array_equal(h, np.array([[1.0, 0.0], [1.5, 0.0]]))


def test_joint_entropy_is_the_sum_of_the_marginal_entropies() -> None:
    m = np.array([[0.5, 0.5], [0.25, 0.75], [1.0, 0.0]])
    assert joint_entropy(m) == pytest.approx(1.0 + 0.811278124459133 + 0.0, abs=1e-12)
    assert joint_entropy(m.reshape(3, 1, 2)) == pytest.approx(joint_entropy(m), abs=1e-15)


def test_information_gain_by_hand() -> None:
    start = np.array([[0.5, 0.5], [0.5, 0.5], [0.25, 0.75]])
    now = np.array([[1.0, 0.0], [0.5, 0.5], [0.5, 0.5]])
    # (1 - 0) + (1 - 1) + (0.811278 - 1)
    assert information_gain(start, now) == pytest.approx(1.0 + 0.0 + (0.811278124459133 - 1.0), abs=1e-12)
    assert information_gain(now, start) == pytest.approx(-information_gain(start, now), abs=1e-15)
    assert information_gain(start, start) == 0.0


def test_accuracy_score_by_hand() -> None:
    marginals = np.array([[[0.2, 0.8, 0.0], [0.6, 0.3, 0.1]], [[0.1, 0.1, 0.8], [1 / 3, 1 / 3, 1 / 3]]])
    truth = np.array([[1, 0], [2, 2]])
    assert accuracy_score(marginals, truth) == pytest.approx(0.8 + 0.6 + 0.8 + 1 / 3, abs=1e-12)
    assert accuracy_score(marginals, np.array([[0, 2], [0, 1]])) == pytest.approx(0.2 + 0.1 + 0.1 + 1 / 3, abs=1e-12)


# -- the engine's entropy bookkeeping ---------------------------------------------------------------
@pytest.fixture(scope="module")
def mars(mars_pack) -> knowledge.KnowledgeModel:
    return knowledge.load(mars_pack)


def test_the_prior_entropy_by_hand(mars) -> None:
    b = Belief(mars, 3, 4)
    prior = mars.variables["L"].table
    h = -sum(float(p) * math.log2(float(p)) for p in prior)
    assert b.entropy() == pytest.approx(12 * h, abs=1e-12)


@pytest.mark.parametrize("kernels", [True, False], ids=["kernels", "forest"])
def test_the_entropy_change_of_every_update_is_the_entropy_difference(mars, kernels) -> None:
    model = mars if kernels else mars.without_kernels()
    b = Belief(model, 3, 3)
    start = b.target_marginals()
    rng = np.random.default_rng(8)
    changes = []

    def check(dh: float, h0: float) -> None:
        assert dh == pytest.approx(b.entropy() - h0, abs=1e-12)
        assert b.entropy() == pytest.approx(joint_entropy(b.target_marginals()), abs=1e-12)
        changes.append(dh)

    for step in range(30):
        cell = (int(rng.integers(3)), int(rng.integers(3)))
        h0 = b.entropy()
        kind = step % 5
        if kind == 0:
            r = b.add_instance("rock", cell)
            check(b.update("Z_colour", cell, int(rng.integers(3)), instance=r), h0)
        elif kind == 1 and b.n_instances("rock", cell):
            check(b.update_view(cell, {"Z_size": int(rng.integers(3)), "Z_circularity": rng.random(3) + 0.1},
                                instance=0), h0)
        elif kind == 2:
            check(b.update("U", cell, rng.random(3) + 0.05), h0)
        elif kind == 3:
            cells = [(int(rng.integers(3)), int(rng.integers(3))) for _ in range(6)]
            check(b.update_many("U", cells, rng.integers(3, size=6)), h0)
        else:
            check(b.survey("rock", cell, 100), h0)
    assert any(abs(d) > 1e-3 for d in changes)  # the readings did change the entropy
    # information gain = minus the sum of the changes
    assert information_gain(start, b.target_marginals()) == pytest.approx(-sum(changes), abs=1e-10)
    b.refine()
    assert b.entropy() == pytest.approx(joint_entropy(b.target_marginals()), abs=1e-12)


def test_the_entropy_change_of_evidence_on_the_target(mars) -> None:
    b = Belief(mars, 1, 2)
    prior = mars.variables["L"].table
    h = -sum(float(p) * math.log2(float(p)) for p in prior)
    assert b.update("L", (0, 1), "crater") == pytest.approx(-h, abs=1e-12)
    lik = np.array([1.0, 1.0, 0.0])
    post = prior * lik / (prior * lik).sum()
    h_post = -sum(float(p) * math.log2(float(p)) for p in post if p > 0)
    assert b.update("L", (0, 0), lik) == pytest.approx(h_post - h, abs=1e-12)


def test_accuracy_of_a_belief(mars) -> None:
    b = Belief(mars, 2, 2)
    b.update("L", (0, 0), "riverbed")
    truth = np.array([[1, 0], [2, 2]])
    m = b.target_marginals()
    expected = 1.0 + sum(float(mars.variables["L"].table[t]) for t in (0, 2, 2))
    assert accuracy_score(m, truth) == pytest.approx(expected, abs=1e-12)
