"""What geoplan offers: ``planners`` (their options) and ``schema`` (the JSON Schemas of the file formats)."""

from __future__ import annotations

import argparse

from ._args import Add

__all__ = ["add_commands"]


def cmd_planners(args: argparse.Namespace) -> int:
    from ._help import planners_listing

    print(planners_listing())
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from knowledge.schema import schema_path

    path = schema_path()
    if args.mission:
        from geoplan.schema import mission_schema_path

        path = mission_schema_path()
    elif args.experiment:
        from geoplan.experiments import schema_path as experiment_schema

        path = experiment_schema()
    print(path if args.path else path.read_text(encoding="utf-8"))
    return 0


def add_commands(add: Add) -> None:
    """The sub-commands of this module, in the order ``geoplan --help`` lists them."""
    sp = add("planners", cmd_planners, "list the planners and the options each takes (types, ranges, defaults)")

    sp = add("schema", cmd_schema, "print the JSON Schema of knowledge files (for editors)")
    sp.add_argument("--path", action="store_true", help="print where the schema file is instead")
    sp.add_argument("--mission", action="store_true", help="the schema of mission files instead")
    sp.add_argument("--experiment", action="store_true", help="the schema of experiment files instead")
