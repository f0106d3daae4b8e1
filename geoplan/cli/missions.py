"""The commands that play a simulated mission or read a camera image: ``simulate``, ``perceive``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from geoplan.errors import GeoplanError

from ._args import (Add, _budget, _compile_notice, _did_you_mean, _explain, _mission, _planner_options,
                    planner_help)

__all__ = ["add_commands"]


def cmd_simulate(args: argparse.Namespace) -> int:
    from geoplan.files import refuse_overwrite, staged_folder
    from geoplan.report import output_names, write_mission_outputs

    out = Path(args.output)
    figures = _figures(args)
    if out.exists() and not out.is_dir():
        raise GeoplanError(f"{out}: not a folder; give a folder for the mission's outputs")
    refuse_overwrite([out / name for name in output_names(figures)], args.force, "output")  # before any work
    with _compile_notice(args):
        return _simulate(args, out, figures)


def _simulate(args: argparse.Namespace, out: Path, figures: list[str]) -> int:
    from geoplan.files import staged_folder
    from geoplan.report import write_mission_outputs
    from geoplan.simulate import run_mission

    options = _planner_options(args)
    mission = _mission(args.path)
    if args.budget is not None:
        mission = mission.with_budget(args.budget)
    tty = sys.stderr.isatty() and not args.quiet

    def progress(e: dict[str, Any]) -> None:
        line = (f"step {e['step']:3d}  {e['action']:<16} budget left {e['budget_left']:6.1f}  "
                f"IG {e['information_gain']:8.3f} bits  accuracy {e['accuracy']:8.2f}")
        if tty:
            print("\r" + line, end="", file=sys.stderr, flush=True)
        elif not args.quiet:
            print(line, file=sys.stderr)

    explain = (lambda step, diag: print(f"step {step}:\n{_explain(diag)}", file=sys.stderr)) \
        if args.explain else None
    observe = None
    if args.camera == "render":
        from geoplan.perception import Perception, load_perception, render_observer

        from geoplan.mission import resolve_mission_path
        from geoplan.sources import resolve_source

        pack = Path(mission.source or resolve_mission_path(resolve_source(args.path))).parent
        observe = render_observer(Perception(load_perception(args.perception or pack, mission.model)))
    result = run_mission(mission, args.planner, args.seed, options, progress, explain, observe, engine=args.engine)
    if tty:
        print(file=sys.stderr)
    f = result.log["final"]

    def summary() -> None:  # printed before the (slower) figures are drawn
        print(f"{args.planner}: information gain {f['information_gain']:.3f} bits, accuracy {f['accuracy']:.2f} "
              f"(uniform {f['uniform_accuracy']:.2f}) after {f['steps']} steps", flush=True)
        if figures and not args.quiet:
            print(f"drawing {', '.join(figures)} ...", file=sys.stderr, flush=True)

    with staged_folder(out) as tmp:
        files = write_mission_outputs(result, mission, tmp, figures=figures, before_figures=summary)
    for path in files:
        print(f"wrote {out / path.name}")
    return 0


def _figures(args: argparse.Namespace) -> list[str]:
    """The figures ``simulate`` draws: ``--figures`` (comma-separated, ``none``), plus ``--animate``."""
    from geoplan.report import DEFAULT_FIGURES, FIGURES

    if args.figures is None:
        chosen = list(DEFAULT_FIGURES)
    else:
        chosen = [f.strip() for f in args.figures.split(",") if f.strip() and f.strip() != "none"]
        if "all" in chosen:
            chosen = [f for f in chosen if f != "all"] + list(FIGURES)
        for f in chosen:
            if f not in FIGURES:
                raise GeoplanError(f"--figures: unknown figure '{f}'{_did_you_mean(f, FIGURES)} "
                                   f"(figures: {', '.join(FIGURES)}, all or none)")
    if args.animate and "animation" not in chosen:
        chosen.append("animation")
    return [f for f in FIGURES if f in chosen]


def _perception_module() -> ModuleType:
    try:
        import geoplan.perception as perception
    except ImportError as exc:  # scikit-image is an optional extra
        raise GeoplanError(f"perception needs scikit-image ({exc}); install it with pip install 'geoplan[perception]'") \
            from None
    return perception


def cmd_perceive(args: argparse.Namespace) -> int:
    from geoplan.sources import load_source

    perception = _perception_module()
    model = load_source(args.domain)
    where = Path(args.domain)
    config = perception.load_perception(where.parent if where.is_file() else args.domain, model)
    ground = perception.read_image(args.ground) if args.ground else None
    pipeline = perception.Perception(config, ground)
    image = perception.read_image(args.image)
    result, rocks = pipeline.perceive(image)
    print(f"{args.image}: {len(rocks)} rock(s)")
    for k, rock in enumerate(rocks, start=1):
        cats = ", ".join(f"{f.variable}={f.states[rock.categories[f.variable]]}" for f in config.features.values())
        print(f"  rock {k}: centroid ({rock.centroid[1]:.1f}, {rock.centroid[0]:.1f}) px, {rock.pixels} px; "
              f"circularity {rock.circularity:.3f}, size {rock.size:.2f} sub-cells^2, colour {rock.colour:.3f}; {cats}")
    if args.output:
        from geoplan.perception.overlay import write_overlay

        write_overlay(image, result, rocks, args.output)
        print(f"wrote {args.output}")
    return 0


def add_commands(add: Add) -> None:
    """The sub-commands of this module, in the order ``geoplan --help`` lists them."""
    from geoplan.report import DEFAULT_FIGURES, FIGURE_FILES, FIGURE_HELP

    from ._help import planners_epilog

    figures_epilog = ("figures (--figures NAME,NAME; each written to OUTDIR): "
                      + "; ".join(f"{n} ({FIGURE_FILES[n]}): {h}" for n, h in FIGURE_HELP.items()))
    sp = add("simulate", cmd_simulate, "run a simulated mission; write its log and figures",
             planners_epilog() + ". " + figures_epilog)
    sp.add_argument("path", metavar="PATH", help="domain pack (with mission.yaml), mission file or pack name")
    sp.add_argument("--planner", "-p", default="greedy", metavar="NAME", help=planner_help())
    sp.add_argument("--budget", "-b", type=_budget, help="sensing budget (default: the mission file's)")
    sp.add_argument("--seed", "-s", type=int, default=0, help="seed of the world, sensors and planner")
    sp.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="planner option, e.g. samples=20 (repeatable)")
    sp.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for mission.json and figures")
    sp.add_argument("--animate", action="store_true", help="also write a GIF of the belief evolving")
    sp.add_argument("--figures", metavar="LIST",
                    help="figures to draw, comma-separated names (below), all or none "
                         f"(default {','.join(DEFAULT_FIGURES)})")
    sp.add_argument("--force", action="store_true", help="replace outputs already in OUTDIR")
    sp.add_argument("--explain", action="store_true",
                    help="print each decision's root children (visits, mean reward, UCB) on stderr (mcts)")
    sp.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    sp.add_argument("--engine", choices=["auto", "tree", "cluster", "loopy"], default="auto",
                    help="belief engine: auto solves small grids exactly (the general engine) and takes the tree "
                         "engine elsewhere where the knowledge fits it; tree; cluster (the general engine); loopy "
                         "(the general engine, never exact)")
    sp.add_argument("--camera", choices=["ideal", "render"], default="ideal",
                    help="ideal: readings drawn from the sensor models (default); render: the camera renders "
                         "images and perception reads them (needs geoplan[perception])")
    sp.add_argument("--perception", metavar="PATH", help="perception file for --camera render (default: the "
                    "pack's perception.yaml)")

    sp = add("perceive", cmd_perceive, "find the rocks in a camera image and their feature categories")
    sp.add_argument("image", metavar="IMAGE", help="camera image (PNG, JPEG, ...) of the camera's size")
    sp.add_argument("--domain", required=True, metavar="PATH", help="domain pack (with perception.yaml) or pack name")
    sp.add_argument("--ground", metavar="IMAGE", help="bare-ground training image (default: one rendered from the "
                    "pack's scene ranges)")
    sp.add_argument("-o", "--output", metavar="FILE", help="overlay to write: superpixel borders, rock/shadow labels")
