"""Helpers the pool workers of tests/test_experiments.py import by name (they must live in a module)."""

from __future__ import annotations

import os
import signal
from typing import Any


def die_at_trial_one(task: Any) -> dict[str, Any]:
    """Run the mission, except at trial 1, where the worker process kills itself (as the OOM killer would)."""
    from geoplan.experiments.executors import _pool_task

    if task.trial == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return _pool_task(task)
