"""What ``geoplan simulate`` writes: the mission log, the timings and the figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO, Callable, Iterable

from .files import atomic_write

if TYPE_CHECKING:  # pragma: no cover
    from .mission import Mission
    from .simulate import MissionResult

__all__ = ["write_mission_outputs", "write_json", "output_names", "FIGURES", "FIGURE_HELP", "DEFAULT_FIGURES"]


def write_json(data: object, path: Path) -> None:
    """Write ``data`` as JSON (keys in order, a newline at the end), atomically."""
    text = (json.dumps(data, indent=1) + "\n").encode("utf-8")
    def write(fh: BinaryIO) -> None:
        fh.write(text)

    atomic_write(path, write, "JSON file")


#: the figures ``geoplan simulate`` can draw, in the order they are drawn
FIGURES = ("truth", "belief", "errors", "metrics", "sensors", "animation")
#: what each figure shows (``geoplan simulate --help`` lists them)
FIGURE_HELP = {
    "truth": "the true target map(s) and instances",
    "belief": "most probable class and certainty, path, explored cells, readings",
    "errors": "where the most probable class is wrong, confusion counts",
    "metrics": "information gain, entropy left %, accuracy (paper's sum, % cells right)",
    "sensors": "readings per sensor and the share of the budget each took",
    "animation": "a GIF of the belief step by step",
}
#: the figures drawn when none are named
DEFAULT_FIGURES = ("truth", "belief", "errors", "metrics", "sensors")
#: the file each figure is written to
FIGURE_FILES = {"truth": "truth.png", "belief": "belief.png", "errors": "errors.png", "metrics": "metrics.png",
                "sensors": "sensors.png", "animation": "belief.gif"}
#: the logs ``geoplan simulate`` always writes
LOG_FILES = ("mission.json", "timings.json")


def output_names(figures: Iterable[str]) -> list[str]:
    """The names of the files ``write_mission_outputs`` writes with these ``figures``."""
    return [*LOG_FILES, *(FIGURE_FILES[f] for f in FIGURES if f in set(figures))]


def write_mission_outputs(result: "MissionResult", mission: "Mission", outdir: str | Path,
                          animate: bool = False, figures: Iterable[str] | None = None,
                          before_figures: Callable[[], None] | None = None) -> list[Path]:
    """Write ``mission.json``, ``timings.json`` and the figures into ``outdir``; return the paths.

    ``figures`` names the figures to draw (:data:`FIGURES`; default :data:`DEFAULT_FIGURES`,
    plus the animation if ``animate``); ``before_figures`` is called once the logs are written,
    before the (slower) figures are drawn.
    """
    from .plots.mission import animate_belief, plot_belief, plot_errors, plot_metrics, plot_sensors, plot_truth

    chosen = set(DEFAULT_FIGURES if figures is None else figures)
    if animate:
        chosen.add("animation")
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "mission.json", out / "timings.json"]
    write_json(result.log, files[0])
    write_json(result.timings, files[1])
    if before_figures is not None:
        before_figures()
    draw = {"truth": plot_truth, "belief": plot_belief, "errors": plot_errors, "metrics": plot_metrics,
            "sensors": plot_sensors, "animation": animate_belief}
    for name in FIGURES:
        if name in chosen:
            draw[name](result, mission, out / FIGURE_FILES[name])
            files.append(out / FIGURE_FILES[name])
    return files
