"""The commands on knowledge and packs: ``validate``, ``check``, ``show``, ``query``, ``import``, ``export``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable

from geoplan.errors import GeoplanError, KnowledgeError

from ._args import Add, _budget, _compile_notice, _evidence, _grid

__all__ = ["add_commands"]


def cmd_validate(args: argparse.Namespace) -> int:
    from geoplan.mission import is_mission_file, resolve_mission_path, validate_mission
    from geoplan.sources import resolve_source
    from knowledge.loader import resolve_path, validate

    status = 0
    for source in args.paths:
        try:
            where = resolve_source(source)
            # a folder is a pack: its knowledge file, and its mission.yaml when it has one
            checks: list[tuple[Path, Callable[[Path], list[Any]]]] = []
            if where.is_dir():
                checks.append((resolve_path(where), validate))
                if (where / "mission.yaml").is_file():
                    checks.append((resolve_mission_path(where), validate_mission))
            elif is_mission_file(where):
                checks.append((where, validate_mission))
            else:
                checks.append((resolve_path(where), validate))
        except KnowledgeError as exc:
            print(exc, file=sys.stderr)
            status = 1
            continue
        shown: set[str] = set()
        for path, check in checks:
            diags = [d for d in check(path) if str(d) not in shown]  # a pack's knowledge errors once
            shown.update(str(d) for d in diags)
            errors = [d for d in diags if d.severity == "error"]
            for d in diags:
                print(d, file=sys.stderr)
            if errors:
                print(f"{path}: {len(errors)} error(s)", file=sys.stderr)
                status = 1
            elif not args.quiet:
                print(f"{path}: valid")
    return status


def cmd_check(args: argparse.Namespace) -> int:
    from geoplan.testing import check_domain

    status = 0
    for source in args.paths:
        with _compile_notice(args):
            report = check_domain(source, budget=args.budget, seed=args.seed, planners=args.planner or None)
        if args.json:
            print(json.dumps(report.to_json()))
        else:
            print(report)
        if not report.ok:
            status = 1
    return status


def cmd_show(args: argparse.Namespace) -> int:
    from geoplan.sources import load_source

    from geoplan.files import refuse_overwrite

    if args.output:
        refuse_overwrite([args.output], args.force)
    model = load_source(args.path)
    print(model.summary())
    if args.output:
        from geoplan.plots.network import draw_network

        draw_network(model, args.output, grid=args.grid)
        print(f"wrote {args.output}")
    return 0


def cmd_query(args: argparse.Namespace) -> int:
    from geoplan.query import run_query

    evidence: dict[str, str] = {}
    for node, state in args.evidence:
        if node in evidence:
            raise GeoplanError(f"'{node}' is given twice as evidence; a node has one state (a repeated "
                               f"reading is its own node, e.g. '{node}@1')")
        evidence[node] = state
    result = run_query(args.path, evidence, args.target, grid=args.grid,
                       instances=args.instances, engine=args.engine)
    if args.json:
        print(json.dumps(result, indent=None))
    else:
        for var, dist in result.items():
            print(var)
            for state, p in dist.items():
                print(f"  {state:<20} {p:.6f}")
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    from knowledge.interchange import import_network, to_yaml

    from geoplan.files import atomic_write, refuse_overwrite

    refuse_overwrite([args.output], args.force)
    model = import_network(args.network)
    text = to_yaml(model).encode("utf-8")
    atomic_write(args.output, lambda fh: fh.write(text), "knowledge file")
    print(f"wrote {args.output} ({len(model.variables)} variables)")
    if Path(args.network).name.lower().removesuffix(".gz").endswith(".uai"):
        print("note: UAI holds no state names: the states are named s0, s1, ... in the file's order",
              file=sys.stderr)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from geoplan.sources import load_source
    from knowledge.interchange import export_network

    from geoplan.files import refuse_overwrite

    refuse_overwrite([args.output], args.force)
    model = load_source(args.path)
    export_network(model, args.output, args.format, grid=args.grid)
    print(f"wrote {args.output}")
    if args.format == "uai":
        print("note: UAI holds no state names: the states are numbered 0, 1, ... in the order of each "
              "variable's 'states'", file=sys.stderr)
    return 0


def add_commands(add: Add) -> None:
    """The sub-commands of this module, in the order ``geoplan --help`` lists them."""
    sp = add("validate", cmd_validate, "check knowledge and mission files; print every problem with its line")
    sp.add_argument("paths", nargs="+", metavar="PATH",
                    help="knowledge file, mission file, domain-pack folder (both files) or built-in pack name")
    sp.add_argument("-q", "--quiet", action="store_true", help="print nothing for valid files")

    sp = add("check", cmd_check, "check that a domain pack is ready: validate, tile, sample a world, play "
             "one short seeded mission per planner twice and compare the logs")
    sp.add_argument("paths", nargs="+", metavar="PATH",
                    help="domain-pack folder, mission file or pack name")
    sp.add_argument("--budget", "-b", type=_budget, default=None,
                    help="budget of the short missions (default 6, at most the mission's)")
    sp.add_argument("--seed", "-s", type=int, default=0, help="seed of the world and the missions")
    sp.add_argument("--planner", "-p", action="append", metavar="NAME",
                    help="check only this planner (repeatable; default: every registered one)")
    sp.add_argument("--json", action="store_true", help="print the findings as JSON")
    sp.add_argument("-q", "--quiet", action="store_true", help="no compile notice")

    sp = add("show", cmd_show, "summarise a knowledge model and draw its network")
    sp.add_argument("path", metavar="PATH", help="knowledge file, domain pack, pack name or network file")
    sp.add_argument("--grid", type=_grid, metavar="RxC", help="draw a small tiled grid with its spatial links")
    sp.add_argument("-o", "--output", metavar="FILE", help="figure to write (.png or .svg)")
    sp.add_argument("--force", action="store_true", help="replace FILE if it exists")

    sp = add("query", cmd_query, "posterior of target nodes given evidence")
    sp.add_argument("path", metavar="PATH", help="knowledge file, domain pack, pack name or network file")
    sp.add_argument("--evidence", "-e", type=_evidence, action="append", default=[], metavar="VAR=STATE",
                    help="observed state of a node (repeatable); tiled nodes are named like 'U[0,1]'")
    sp.add_argument("--target", "-t", action="append", required=True, metavar="VAR",
                    help="node whose posterior is wanted (repeatable)")
    sp.add_argument("--grid", type=_grid, metavar="RxC", help="tile the domain over this grid")
    sp.add_argument("--instances", type=int, default=None, metavar="N",
                    help="instances per cell of each instance plate when tiled (default: those the "
                         "evidence names)")
    sp.add_argument("--json", action="store_true", help='print {"VAR": {"state": probability}}')
    sp.add_argument("--engine", choices=["exact", "loopy", "online"], default="exact",
                    help="exact: pgmpy variable elimination (default); loopy: loopy belief propagation; "
                         "online: the belief a mission holds (exact on grids small enough, docs/model.md section 8.7), "
                         "evidence folded in the order given")

    sp = add("import", cmd_import, "convert a BIF, XMLBIF, NET or UAI network into a knowledge file")
    sp.add_argument("network", metavar="NET", help="a .bif, .xmlbif, .net or .uai file (optionally .gz)")
    sp.add_argument("-o", "--output", required=True, metavar="FILE", help="knowledge file to write")
    sp.add_argument("--force", action="store_true", help="replace FILE if it exists")

    sp = add("export", cmd_export, "write a knowledge model in an interchange format")
    sp.add_argument("path", metavar="PATH", help="knowledge file, domain pack, pack name or network file")
    sp.add_argument("--format", "-f", required=True, choices=["bif", "xmlbif", "uai", "net"])
    sp.add_argument("--grid", type=_grid, metavar="RxC", help="export the tiled network over this grid")
    sp.add_argument("-o", "--output", required=True, metavar="FILE", help="file to write")
    sp.add_argument("--force", action="store_true", help="replace FILE if it exists")
