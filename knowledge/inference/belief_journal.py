"""Keeping a tree-engine belief's state and putting it back: copies, saved arrays and trials.

:meth:`TreeJournal.trial` records what the readings inside a ``with`` block change (a
:class:`_Journal`: the targets' arrays whole, the rows of each unit copy before its first
change, the registry entries added, the copy count) and undoes it on leaving the block; the
one-call all-or-nothing update of several readings (``Belief.update_view``) uses the same
journal.  :meth:`TreeJournal.copy` and :meth:`TreeJournal.to_arrays` /
:meth:`TreeJournal.from_arrays` copy and save the whole state.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from typing import Iterator, Mapping, TypeVar

import numpy as np

from ..errors import InferenceError
from ..language import KnowledgeModel
from .belief_state import TreeState
from .interface import Cell

__all__ = ["TreeJournal"]

_B = TypeVar("_B", bound="TreeJournal")


class TreeJournal(TreeState):
    """Copies, saving and trials of a tree-engine belief (a part of
    :class:`~knowledge.inference.belief.Belief`)."""

    # -- copying -------------------------------------------------------------------------
    def copy(self: _B) -> _B:
        """An independent copy (arrays copied; the compiled plan is shared)."""
        new = type(self).__new__(type(self))
        new.model, new.plan = self.model, self.plan
        n = self.n_copies
        new.ev, new.zc, new.marg, new.ent = self.ev.copy(), self.zc.copy(), self.marg.copy(), self.ent.copy()
        cap = max(n, 1) * 2
        new.copy_type = np.zeros(cap, dtype=np.int64)
        new.copy_cell = np.zeros(cap, dtype=np.int64)
        new.lam = np.ones((cap, *self.lam.shape[1:]))
        new.msg = np.ones((cap, *self.msg.shape[1:]))
        new.gst = np.ones((cap, self.gst.shape[1]))
        for a, b in ((new.copy_type, self.copy_type), (new.copy_cell, self.copy_cell), (new.lam, self.lam),
                     (new.msg, self.msg), (new.gst, self.gst)):
            a[:n] = b[:n]
        new.n_copies = n
        new._instances = {key: [list(x) for x in v] for key, v in self._instances.items()}
        new._cell_units = dict(self._cell_units)
        new._surveys = dict(self._surveys)
        new._survey_factor = {key: v.copy() for key, v in self._survey_factor.items()}
        new._rated = dict(self._rated)
        new._clutter = dict(self._clutter)
        new._journal = None
        if getattr(self, "_conv_marg", None) is not None:
            new._conv_marg = self._conv_marg.copy()
        new._scratch()
        return new

    # -- saving --------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The whole state as named arrays (for ``numpy.savez``); see :meth:`from_arrays`."""
        n = self.n_copies
        registry = {
            "instances": [[plate, list(cell), lst] for (plate, cell), lst in self._instances.items()],
            "cell_units": [[t, list(cell), c] for (t, cell), c in self._cell_units.items()],
            "surveys": [[plate, list(cell), list(v)] for (plate, cell), v in self._surveys.items()],
            "survey_factor": [[list(cell), v.tolist()] for cell, v in self._survey_factor.items()],
            "grid": [self.rows, self.cols],
        }
        if self._rated:
            registry["rated"] = [[plate, list(cell), [list(e) for e in v]] for (plate, cell), v in self._rated.items()]
        if self._clutter:
            registry["clutter"] = [[c, w, [[r, list(lik)] for r, lik in reads], list(g)]
                                   for c, (w, reads, g) in self._clutter.items()]
        return {"ev": self.ev, "zc": self.zc, "marg": self.marg, "ent": self.ent, "copy_type": self.copy_type[:n],
                "copy_cell": self.copy_cell[:n], "lam": self.lam[:n], "msg": self.msg[:n], "gst": self.gst[:n],
                "registry": np.array(json.dumps(registry)),
                "conv_marg": self._conv_snapshot()}

    def _conv_snapshot(self) -> np.ndarray:
        snap = getattr(self, "_conv_marg", None)
        return np.zeros((0, self.marg.shape[1])) if snap is None else np.asarray(snap)

    @classmethod
    def from_arrays(cls: type[_B], model: KnowledgeModel, arrays: Mapping[str, np.ndarray]) -> _B:
        """Rebuild a belief saved with :meth:`to_arrays` for the same ``model``."""
        reg = json.loads(str(arrays["registry"]))
        rows, cols = reg["grid"]
        b = cls(model, rows, cols, capacity=max(len(arrays["copy_type"]) * 2, 16))
        if arrays["ev"].shape != b.ev.shape or arrays["lam"].shape[1:] != b.lam.shape[1:]:
            raise InferenceError("the saved belief does not match this knowledge model (different variables "
                                 "or grid); was it saved for another domain?")
        n = len(arrays["copy_type"])
        b.ev[:], b.zc[:], b.marg[:], b.ent[:] = arrays["ev"], arrays["zc"], arrays["marg"], arrays["ent"]
        for name in ("copy_type", "copy_cell", "lam", "msg", "gst"):
            getattr(b, name)[:n] = arrays[name]
        b.n_copies = n
        if "conv_marg" in arrays and len(arrays["conv_marg"]):
            b._conv_marg = np.array(arrays["conv_marg"], dtype=float)
        b._instances = {(plate, tuple(cell)): [list(x) for x in lst] for plate, cell, lst in reg["instances"]}
        b._cell_units = {(int(t), tuple(cell)): int(c) for t, cell, c in reg["cell_units"]}
        b._surveys = {(plate, tuple(cell)): (int(v[0]), int(v[1])) for plate, cell, v in reg["surveys"]}
        b._survey_factor = {tuple(cell): np.array(v) for cell, v in reg["survey_factor"]}
        b._rated = {(plate, tuple(cell)): tuple((float(e[0]), float(e[1]), int(e[2]), int(e[3])) for e in v)
                    for plate, cell, v in reg.get("rated", [])}
        b._clutter = {int(c): (float(w), tuple((str(r), tuple(float(x) for x in lik)) for r, lik in reads),
                               tuple(float(x) for x in g)) for c, w, reads, g in reg.get("clutter", [])}
        return b

    # the doctest below is ClusterBelief.trial's (cluster_journal.py) on this engine: both engines
    # promise the same undo, each through its own journal
    @contextmanager
    def trial(self: _B, local: bool = False) -> Iterator[_B]:
        """Try readings out and undo them afterwards: everything changed inside the ``with`` block
        is restored on leaving it (much cheaper than :meth:`copy` for a few readings).
        ``local`` is accepted for the interface both engines share
        (:class:`~knowledge.inference.interface.PlannerBelief`): the tree engine's updates are
        always local.

        >>> import knowledge
        >>> from knowledge.inference import Belief
        >>> b = Belief(knowledge.load("domains/mars"), 2, 2)
        >>> before = b.entropy()
        >>> with b.trial():
        ...     _ = b.update("U", (0, 0), "high")
        >>> b.entropy() == before
        True
        """
        if self._journal is not None:
            raise InferenceError("trials do not nest; copy() the belief instead")
        self._journal = _Journal(self.n_copies, self)
        try:
            yield self
        finally:
            journal, self._journal = self._journal, None
            journal.undo(self)


class _Journal:
    """What a trial changed, to be undone: the targets' arrays (saved whole, they are small),
    the rows of the copies it touched, registry entries, the copy count."""

    def __init__(self, n_copies: int, b: TreeState) -> None:
        self.n_copies = n_copies
        self.copies: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.core = (b.ev.copy(), b.zc.copy(), b.marg.copy(), b.ent.copy())
        self.instances: list[tuple[str, Cell]] = []
        self.cell_units: list[tuple[int, Cell]] = []
        self.surveys: list[tuple[tuple[str, Cell], tuple[int, int] | None, np.ndarray | None]] = []
        self.side = (b._rated, dict(b._clutter))

    def undo(self, b: TreeState) -> None:
        for c, (lam, msg, gst) in self.copies.items():
            b.lam[c], b.msg[c], b.gst[c] = lam, msg, gst
        b.ev[:], b.zc[:], b.marg[:], b.ent[:] = self.core
        for inst_key in reversed(self.instances):
            lst = b._instances[inst_key]
            lst.pop()
            if not lst:
                del b._instances[inst_key]
        for unit_key in self.cell_units:
            del b._cell_units[unit_key]
        for key, old, factor in reversed(self.surveys):
            if old is None:
                b._surveys.pop(key, None)
            else:
                b._surveys[key] = old
            if factor is None:
                b._survey_factor.pop(key[1], None)
            else:
                b._survey_factor[key[1]] = factor
        b._rated, b._clutter = self.side[0], dict(self.side[1])
        b.n_copies = self.n_copies
