"""Keeping a general-engine belief's state and putting it back: trials, deferred updates,
copies and saved arrays.

A :class:`_Snapshot` holds the arrays a trial or an all-or-nothing update may change (the
cells' beliefs and local factors, the factors' tables and messages, the instances' rows, the
registry); :meth:`ClusterJournal.trial` and :meth:`ClusterJournal.deferred` take one and put
it back.  :meth:`ClusterJournal.copy` and :meth:`ClusterJournal.to_arrays` /
:meth:`ClusterJournal.from_arrays` copy and save the whole state.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, TypeVar

import numpy as np

from ..errors import InferenceError
from ..language import KnowledgeModel
from . import cluster_kernels as _ck
from .cluster_state import ClusterState, ImpossibleEvidence, _Impossible

__all__ = ["ClusterJournal", "FORMAT"]

K: Any = _ck
#: format version of :meth:`ClusterBelief.to_arrays`
FORMAT = 1


@dataclass
class _Snapshot:
    """What a trial or an all-or-nothing update may change, to be put back."""

    n_f: int
    n_e: int
    arrays: dict[str, np.ndarray]
    lam: dict[str, np.ndarray]
    registry: tuple[Any, ...]


_C = TypeVar("_C", bound="ClusterJournal")


class ClusterJournal(ClusterState):
    """Trials, deferred updates, copies and saving of a general-engine belief (a part of
    :class:`~knowledge.inference.cluster.ClusterBelief`)."""

    # -- snapshots (trials and all-or-nothing updates) ------------------------------------
    def _take(self) -> _Snapshot:
        n_f = self.n_f
        arrays = {"bel": self.bel.copy(), "logloc": self.logloc.copy(), "ent": self.ent.copy(),
                  "head": self.head.copy(), "mh": self.mh[:n_f].copy(), "mw": self.mw[:n_f].copy(),
                  "G": self.G[:n_f].copy()}
        reg = ({k: list(v) for k, v in self._instances.items()}, dict(self._surveys),
               {k: list(v) for k, v in self._inst_f.items()}, self._rated, dict(self._clutter))
        return _Snapshot(n_f, self.n_e, arrays, {k: v.copy() for k, v in self._lam.items()}, reg)

    def _restore(self, s: _Snapshot) -> None:
        a = s.arrays
        self.bel[:], self.logloc[:], self.ent[:], self.head[:] = a["bel"], a["logloc"], a["ent"], a["head"]
        n_f = s.n_f
        self.mh[:n_f], self.mw[:n_f], self.G[:n_f] = a["mh"], a["mw"], a["G"]
        self.n_f, self.n_e = n_f, s.n_e
        self._lam = {k: v.copy() for k, v in s.lam.items()}
        inst, surv, inst_f, rated, clutter = s.registry
        self._instances = {k: list(v) for k, v in inst.items()}
        self._surveys = dict(surv)
        self._rated, self._clutter = rated, dict(clutter)
        self._inst_f = {k: list(v) for k, v in inst_f.items()}
        self._pending.clear()
        self._moved.clear()

    # the doctest below is Belief.trial's (belief_journal.py) on this engine: both engines
    # promise the same undo, each through its own journal
    @contextmanager
    def trial(self: _C, local: bool = False) -> Iterator[_C]:
        """Try readings out and undo them afterwards (updates use ``trial_tol`` inside).

        With ``local`` every update inside is the cheap local update of planners' rollouts
        (:func:`~knowledge.inference.cluster_kernels.local_update`: the factor that received the
        evidence, then once the kernel factors of each cell that moved; no residual schedule),
        as the compiled rollout of :mod:`geoplan.planners._rollout_cluster` does.

        >>> import knowledge
        >>> from knowledge.inference import ClusterBelief
        >>> b = ClusterBelief(knowledge.load("domains/mars"), 2, 2)
        >>> before = b.entropy()
        >>> with b.trial():
        ...     _ = b.update("U", (0, 0), "high")
        >>> b.entropy() == before
        True
        """
        if self._in_trial:
            raise InferenceError("trials do not nest; copy() the belief instead")
        snap = self._take()
        if self._xsolver is not None:  # gains inside are changes of the engine's own belief (entropy)
            self._anchor = (self.entropy(), float(self.ent.sum()))
        self._in_trial = True
        self._local = bool(local)
        try:
            yield self
        finally:
            self._in_trial = False
            self._local = False
            self._restore(snap)

    @contextmanager
    def deferred(self: _C) -> Iterator[_C]:
        """Fold several readings in and propagate once at the end (all or nothing).

        Inside the block updates return 0.0; read :meth:`entropy` afterwards.
        """
        if self._deferred:
            yield self
            return
        snap = None if self._in_trial else self._take()
        self._deferred = 1
        try:
            yield self
        except BaseException as exc:
            self._deferred = 0
            if snap is not None:
                self._restore(snap)
            if isinstance(exc, _Impossible):
                raise ImpossibleEvidence("the evidence has probability zero given the evidence so far; nothing "
                                         "was changed") from None
            raise
        self._deferred = 0
        status, _ = self._run(self._tol(), self._cap())
        if status == K.OK and snap is not None and not self._exact_possible():
            status = K.IMPOSSIBLE  # impossible as a whole (docs/model.md section 8.7)
        if status != K.OK:
            if snap is not None:
                self._restore(snap)
            raise ImpossibleEvidence("the evidence has probability zero given the evidence so far; nothing was "
                                     "changed")

    def copy(self: _C) -> _C:
        """An independent copy (the compiled plan is shared)."""
        new = type(self).__new__(type(self))
        new.__dict__.update(self.__dict__)
        for name in ("logloc", "bel", "ent", "fh", "fk", "fp", "fkp", "G", "mh", "mw", "inq", "queue", "head",
                     "enext", "ef", "eslot"):
            setattr(new, name, getattr(self, name).copy())
        new._lam = {k: v.copy() for k, v in self._lam.items()}
        new._inst_f = {k: list(v) for k, v in self._inst_f.items()}
        new._instances = {k: list(v) for k, v in self._instances.items()}
        new._surveys = dict(self._surveys)
        new._rated = dict(self._rated)
        new._clutter = dict(self._clutter)
        new._pending = []
        new._snap, new._deferred, new._in_trial, new._local, new._moved, new._view = None, 0, False, False, [], None
        new._scratch()
        if self._xsolver is not None:  # the copy solves afresh (reusing the cells' tables)
            new._xsolver = type(self._xsolver)(self._xsolver.layout, dict(self._xsolver.tables))
            new._xkey, new._xres = None, None
        return new

    # -- saving ------------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The whole state as named arrays (for ``numpy.savez``); see :meth:`from_arrays`."""
        n_f, n_e = self.n_f, self.n_e
        reg = {"format": FORMAT, "engine": self.engine, "grid": [self.rows, self.cols],
               "instances": [[pl, list(c), v] for (pl, c), v in self._instances.items()],
               "surveys": [[pl, list(c), list(v)] for (pl, c), v in self._surveys.items()],
               "inst_f": self._inst_f, "n_f": n_f, "n_e": n_e, "exact": self._xsolver is not None}
        if self._rated:
            reg["rated"] = [[pl, list(c), [list(e) for e in v]] for (pl, c), v in self._rated.items()]
        if self._clutter:
            reg["clutter"] = [[pl, i, w.tolist(), lc, off] for (pl, i), (w, lc, off) in self._clutter.items()]
        out = {"logloc": self.logloc, "bel": self.bel, "ent": self.ent, "fh": self.fh[:n_f], "fk": self.fk[:n_f],
               "fp": self.fp[:n_f], "fkp": self.fkp[:n_f], "G": self.G[:n_f], "mh": self.mh[:n_f],
               "mw": self.mw[:n_f], "head": self.head, "enext": self.enext[:n_e], "ef": self.ef[:n_e],
               "eslot": self.eslot[:n_e], "registry": np.array(json.dumps(reg))}
        for pl, lam in self._lam.items():
            out[f"lam_{pl}"] = lam[: len(self._inst_f[pl])]
        return {k: np.array(v, copy=True) for k, v in out.items()}

    @classmethod
    def from_arrays(cls: type[_C], model: KnowledgeModel, arrays: Mapping[str, np.ndarray]) -> _C:
        """Rebuild a belief saved with :meth:`to_arrays` for the same ``model``."""
        reg = json.loads(str(arrays["registry"]))
        if reg.get("engine") != cls.engine or reg.get("format") != FORMAT:
            raise InferenceError(f"the saved belief is of engine {reg.get('engine')!r} format {reg.get('format')!r}; "
                                 f"this version reads engine 'cluster' format {FORMAT}")
        rows, cols = reg["grid"]
        b = cls(model, rows, cols, capacity=max(int(reg["n_f"]) * 2, 16),
                exact=False if reg.get("exact") is False else None)  # a loopy belief stays loopy
        if arrays["bel"].shape != b.bel.shape:
            raise InferenceError("the saved belief does not match this knowledge model (different variables or "
                                 "grid); was it saved for another domain?")
        n_f, n_e = int(reg["n_f"]), int(reg["n_e"])
        if n_f > len(b.fh):
            b._grow_factors(n_f)
        b.logloc[:], b.bel[:], b.ent[:], b.head[:] = arrays["logloc"], arrays["bel"], arrays["ent"], arrays["head"]
        for name in ("fh", "fk", "fp", "fkp", "G", "mh", "mw"):
            getattr(b, name)[:n_f] = arrays[name]
        for name in ("enext", "ef", "eslot"):
            getattr(b, name)[:n_e] = arrays[name]
        b.n_f, b.n_e = n_f, n_e
        b._inst_f = {k: list(v) for k, v in reg["inst_f"].items()}
        for pl in b._lam:
            lam = np.asarray(arrays[f"lam_{pl}"])
            b._lam[pl] = np.zeros((max(2 * len(lam), 16), b.plan.plates[pl].ki))
            b._lam[pl][: len(lam)] = lam
        b._instances = {(pl, tuple(c)): list(v) for pl, c, v in reg["instances"]}
        b._surveys = {(pl, tuple(c)): (int(v[0]), int(v[1])) for pl, c, v in reg["surveys"]}
        b._rated = {(pl, tuple(c)): tuple((float(e[0]), float(e[1]), int(e[2]), int(e[3])) for e in v)
                    for pl, c, v in reg.get("rated", [])}
        b._clutter = {(pl, int(i)): (np.array(w, dtype=float), float(lc), float(off))
                      for pl, i, w, lc, off in reg.get("clutter", [])}
        if not b._exact_possible():  # evidence loopy BP accepted that is impossible as a whole:
            b._xsolver = None        # the belief stays loopy BP's, as it was saved
        return b
