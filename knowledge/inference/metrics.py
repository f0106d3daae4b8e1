"""Entropy, information gain and accuracy in bits (docs/model.md section 11).

All functions take marginals with the states on the last axis.
"""

from __future__ import annotations

from typing import cast

import numpy as np

__all__ = ["entropy_bits", "joint_entropy", "information_gain", "accuracy_score"]


def entropy_bits(p: np.ndarray) -> np.ndarray:
    """H(p) = -sum_s p_s log2 p_s over the last axis (0 log 0 = 0).

    >>> float(entropy_bits(np.array([0.5, 0.5])))
    1.0
    """
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, -p * np.log2(np.where(p > 0, p, 1.0)), 0.0)
    return cast("np.ndarray", terms.sum(axis=-1))


def joint_entropy(marginals: np.ndarray) -> float:
    """Joint entropy of independent targets: the sum of their marginal entropies (bits)."""
    return float(entropy_bits(marginals).sum())


def information_gain(start: np.ndarray, now: np.ndarray) -> float:
    """I = sum_n [H(T_n) at start - H(T_n) now] (bits).

    >>> information_gain(np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]))
    1.0
    """
    return joint_entropy(start) - joint_entropy(now)


def accuracy_score(marginals: np.ndarray, truth: np.ndarray) -> float:
    """sum_n b_n(true state of T_n).

    Parameters
    ----------
    marginals : ndarray, shape (..., K)
    truth : ndarray of int, shape (...)

    >>> accuracy_score(np.array([[0.2, 0.8], [0.6, 0.4]]), np.array([1, 0]))
    1.4
    """
    m = np.asarray(marginals, dtype=float)
    t = np.asarray(truth, dtype=np.int64)
    return float(np.take_along_axis(m, t[..., None], axis=-1).sum())
