"""The fused draw-and-fold rule equals drawing (sample_copy) then folding (update_copy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import knowledge
from knowledge.inference import Belief
from knowledge.inference import kernels as K

MARS = Path(__file__).resolve().parent.parent / "domains" / "mars"


def _belief() -> Belief:
    b = Belief(knowledge.load(MARS), 4, 4)
    rng = np.random.default_rng(3)
    for cell in [(1, 1), (1, 2), (2, 2)]:
        for _ in range(2):
            i = b.add_instance("rock", cell)
            b.update_view(cell, {"Z_colour": int(rng.integers(3)), "Z_size": int(rng.integers(3))}, instance=i)
    b.update("U", (2, 1), "high")
    return b


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fused_rule_is_sample_then_update(seed: int) -> None:
    a, b = _belief(), _belief()
    p = a.plan
    chans = np.array([p.channel_of(v) for v in ("Z_circularity", "Z_size", "Z_colour")], dtype=np.int64)
    rock = a._instances[("rock", (1, 2))][1][0]
    out_a = np.zeros(3, dtype=np.int64)
    out_b = np.zeros(3, dtype=np.int64)
    ra, rb = np.random.default_rng(seed), np.random.default_rng(seed)
    for _ in range(5):  # the same rock read again and again
        assert K.sample_update_copy(rock, chans, out_a, ra, a._S(), p.arrays, a._W) == K.OK
        K.sample_one(rock, chans, out_b, rb, *b._plain())  # the entry points take plain tuples
        liks = np.zeros((3, p.kmax))
        liks[np.arange(3), out_b] = 1.0
        status, _ = K.update_one(rock, chans, liks, np.zeros(0, dtype=np.int64), np.zeros((0, p.kmax)), *b._plain(),
                                 False)
        assert status == K.OK
        assert np.array_equal(out_a, out_b)
    n = a.n_copies
    for name in ("marg", "ev", "zc"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-15), name
    assert np.allclose(a.lam[:n], b.lam[:n], atol=1e-15) and np.allclose(a.msg[:n], b.msg[:n], atol=1e-15)
