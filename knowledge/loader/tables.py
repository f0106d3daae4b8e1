"""The tables pass: priors and CPTs in the keyed and the array form, checked to sum to 1."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from .._yaml import Node
from ..language import Variable
from ._common import SUM_TOLERANCE, _count, _fmt, _number, _unknown_and_missing
from .kernels import KernelChecks

class TableChecks(KernelChecks):
    """Priors and conditional tables (each variable's kernel is read with its table)."""

    def distribution(self, node: Node, states: tuple[str, ...], owner: str, context: str,
                     at: tuple[int, int] | None = None) -> np.ndarray | None:
        """One distribution over ``states``: a mapping state -> p or a list in state order.

        Problems about the whole distribution are reported at ``at`` (the key holding it).
        """
        label = f"{owner}" + (f" given {context}" if context else "")
        where = at or (node.line, node.column)
        if node.kind == "mapping":
            unknown, missing = _unknown_and_missing(node.value, states)
            for s, hint in unknown.items():
                self.err(node.pos_of(s), f"unknown state '{s}' of '{owner}' in the distribution of {label}",
                         hint or f"the states of '{owner}' are: {', '.join(states)}", key=s)
            for s in missing:
                self.err(where, f"the distribution of {label} lacks state '{s}'",
                         f"give a probability for each of: {', '.join(states)}", key=s)
            if unknown or missing:
                return None
            items = [(s, node.value[s]) for s in states]
        elif node.kind == "list":
            if len(node.value) != len(states):
                self.err(node, f"the distribution of {label} has {_count(len(node.value), 'entry', 'entries')}, "
                               f"expected {len(states)} (one per state: {', '.join(states)})",
                         "give one probability per state, in the order of 'states'")
                return None
            items = list(zip(states, node.value))
        else:
            self.err(node, f"the distribution of {label} must be a mapping state: probability "
                           f"or a list, found a {node.kind} ({node.shown})",
                     f"write e.g. '{{{', '.join(f'{s}: ...' for s in states)}}}'")
            return None
        values = []
        for s, v in items:
            p = _number(v)
            if p is None:
                self.err(v, f"P({owner}={s}) of {label} must be a number, found a {v.kind} ({v.shown})",
                         "write a probability between 0 and 1, e.g. 0.25", key=s)
            elif not math.isfinite(p) or p < 0.0 or p > 1.0:
                self.err(v, f"P({owner}={s}) of {label} is {_fmt(p)}, outside [0, 1]",
                         "a probability lies between 0 and 1", key=s)
            else:
                values.append(p)
        if len(values) < len(items):
            return None
        total = math.fsum(values)
        if abs(total - 1.0) > SUM_TOLERANCE:
            self.err(where, f"the distribution of {label} sums to {_fmt(total)}, expected 1 "
                            f"(within {SUM_TOLERANCE:g})",
                     "adjust the probabilities so that they sum to 1")
            return None
        return np.array(values)

    def table(self, name: str, h: dict[str, Any], variables_states: dict[str, tuple[str, ...]]) -> np.ndarray | None:
        vnode: Node = h["node"]
        states: tuple[str, ...] = h["states"]
        parents = [p for p, _ in h["parents"]]
        vm = vnode.value
        prior = vm.get("prior") if h["sensor"] is None else None  # readings: flagged as unknown key
        cpt = vm.get("cpt")
        if not parents:
            if cpt is not None:
                self.err(vnode.pos_of("cpt"), f"'{name}' has no parents, so it takes a 'prior', not a 'cpt'",
                         "rename 'cpt' to 'prior' (or add its 'parents')" if prior is None
                         else "remove the 'cpt' (or add its 'parents')", key="cpt")
                return None
            if prior is None:
                self.err(h["name_pos"], f"'{name}' has no parents and lacks its 'prior'",
                         f"add e.g. 'prior: {{{', '.join(f'{s}: ...' for s in states)}}}'", key="prior")
                return None
            return self.distribution(prior, states, name, "", vnode.pos_of("prior"))
        if prior is not None:
            self.err(vnode.pos_of("prior"), f"'{name}' has parents ({', '.join(parents)}), so it takes a 'cpt', "
                                            f"not a 'prior'",
                     "rename 'prior' to 'cpt' keyed by the parents' states" if cpt is None
                     else "remove the 'prior' (or the 'parents')", key="prior")
            return None
        if cpt is None:
            if h["sensor"] is not None:
                return None  # reported as a missing key of the reading
            self.err(h["name_pos"], f"'{name}' lacks its 'cpt' (P({name} | {', '.join(parents)}))",
                     f"add 'cpt:' keyed by the states of '{parents[0]}' "
                     f"({', '.join(variables_states[parents[0]])})", key="cpt")
            return None
        pstates = [variables_states[p] for p in parents]
        shape = (len(states), *[len(s) for s in pstates])
        out = np.zeros(shape)
        if cpt.kind == "list":
            return self.array_table(cpt, name, states, parents, pstates, out)
        if cpt.kind != "mapping":
            self.err(cpt, f"the cpt of '{name}' must be a mapping keyed by the states of "
                          f"'{parents[0]}' or a list of rows, found a {cpt.kind} ({cpt.shown})",
                     f"write e.g. 'cpt: {{{pstates[0][0]}: ..., {pstates[0][1]}: ...}}'", key="cpt")
            return None
        ok = self.keyed(cpt, name, states, parents, pstates, 0, (), out, vnode.pos_of("cpt"))
        return out if ok else None

    def array_table(self, cpt: Node, name: str, states: tuple[str, ...], parents: list[str],
                    pstates: list[tuple[str, ...]], out: np.ndarray) -> np.ndarray | None:
        """The array form: one row per parent configuration, the last parent varying fastest."""
        n_rows = int(np.prod(out.shape[1:]))
        if len(cpt.value) != n_rows:
            sizes = f" ({' x '.join(str(len(s)) for s in pstates)})" if len(pstates) > 1 else ""
            self.err(cpt, f"the array form of the cpt of '{name}' has {_count(len(cpt.value), 'row')}, "
                          f"expected {n_rows}{sizes}: one per configuration of {', '.join(parents)}, "
                          f"the last parent varying fastest",
                     "add or remove rows, or use the keyed form", key="cpt")
            return None
        ok = True
        for row, config in zip(cpt.value, itertools.product(*[range(len(s)) for s in pstates])):
            ctx = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
            d = self.distribution(row, states, name, ctx)
            if d is None:
                ok = False
            else:
                index: tuple[slice | int, ...] = (slice(None), *config)
                out[index] = d
        return out if ok else None

    def keyed(self, node: Node, name: str, states: tuple[str, ...], parents: list[str],
              pstates: list[tuple[str, ...]], depth: int, config: tuple[int, ...], out: np.ndarray,
              at: tuple[int, int]) -> bool:
        """The keyed form below ``config``: a mapping keyed by the states of ``parents[depth]``."""
        parent, pst = parents[depth], pstates[depth]
        ok = True
        done = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
        unknown, missing = _unknown_and_missing(node.value, pst)
        for key, hint in unknown.items():
            extra = f" (extra parent configuration {done + ', ' if done else ''}{parent}={key})"
            self.err(node.pos_of(key), f"unknown state '{key}' of parent '{parent}' in the cpt of '{name}'{extra}",
                     hint or f"the states of '{parent}' are: {', '.join(pst)}", key=key)
            ok = False
        for j, s in enumerate(pst):
            ctx = f"{done + ', ' if done else ''}{parent}={s}"
            child = node.value.get(s)
            if child is None and s not in missing:
                ok = False  # a misspelt key stands for it (reported above)
                continue
            if child is None:
                rest = parents[depth + 1:]
                self.err(at, f"the cpt of '{name}' lacks the parent configuration {ctx}"
                             + (f" (and every {', '.join(rest)} below it)" if rest else ""),
                         f"add an entry '{s}:'", key=s)
                ok = False
                continue
            if depth + 1 == len(parents):
                d = self.distribution(child, states, name, ctx, node.pos_of(s))
                if d is None:
                    ok = False
                else:
                    index: tuple[slice | int, ...] = (slice(None), *config, j)
                    out[index] = d
            elif child.kind != "mapping":
                self.err(child, f"the cpt of '{name}' at {ctx} must be a mapping keyed by the states of "
                                f"'{parents[depth + 1]}', found a {child.kind}",
                         f"the keyed form nests one level per parent ({', '.join(parents)})", key=s)
                ok = False
            else:
                ok = self.keyed(child, name, states, parents, pstates, depth + 1, (*config, j), out,
                                node.pos_of(s)) and ok
        return ok

    def check_tables(self, headers: dict[str, dict[str, Any]]) -> dict[str, Variable]:
        out: dict[str, Variable] = {}
        states = {n: h["states"] for n, h in headers.items() if h["states"] is not None}
        for name, h in headers.items():
            kernel = self.kernel(name, h, headers)
            if h["states"] is None or h["broken"] or any(p not in states for p, _ in h["parents"]):
                continue  # the reason was reported; the table cannot be checked
            table = self.table(name, h, states)
            if table is None:
                continue
            vm = h["node"].value
            out[name] = Variable(
                name=name, states=h["states"], table=table,
                parents=tuple(p for p, _ in h["parents"]), role=h["role"], plate=h["plate"],
                description=self.string(vm.get("description"), "description"),
                state_descriptions=h["desc"], kernel=kernel, sensor=h["sensor"],
            )
        return out

