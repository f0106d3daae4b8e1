"""Say what is happening while numba compiles the kernels (first run only, then cached).

numba announces each compilation that misses its on-disk cache as a ``numba:compile`` event;
:func:`compile_notice` listens to them and, at the first, prints one line and starts a tqdm
indicator counting the compiled functions.  A run whose kernels are all cached prints nothing.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Any, Callable, Iterator, TextIO, cast

__all__ = ["compile_notice", "NOTICE"]

#: the line printed when the first kernel starts compiling
NOTICE = "compiling the numba kernels (first run only; later runs load them from numba's cache) ..."


def _listener_class() -> type:
    from numba.core import event

    class CompileProgress(event.Listener):
        """Count the compilations of one command, with a notice at the first."""

        def __init__(self, stream: TextIO, quiet: bool) -> None:
            self.stream, self.quiet = stream, quiet
            self.depth = 0
            self.compiled = 0
            self.bar: Any = None

        def on_start(self, ev: Any) -> None:
            self.depth += 1
            if self.bar is None and not self.quiet:
                from tqdm import tqdm

                print(NOTICE, file=self.stream, flush=True)
                self.bar = tqdm(desc="kernels compiled", unit=" fn", file=self.stream, leave=False,
                                mininterval=0.5, disable=not self.stream.isatty())

        def on_end(self, ev: Any) -> None:
            self.depth -= 1
            self.compiled += 1
            if self.bar is not None:
                self.bar.update(1)
                if self.depth == 0:
                    self.bar.refresh()

        def close(self) -> None:
            if self.bar is not None:
                self.bar.close()
                print(f"compiled {self.compiled} kernel function(s); they are cached for later runs",
                      file=self.stream, flush=True)
                self.bar = None

    return CompileProgress


@contextmanager
def compile_notice(stream: TextIO | None = None, quiet: bool = False) -> Iterator[None]:
    """Within the block, announce numba compilations on ``stream`` (default stderr)."""
    from numba.core import event

    listener = _listener_class()(sys.stderr if stream is None else stream, quiet)
    cast("Callable[[str, Any], None]", event.register)("numba:compile", listener)
    try:
        yield
    finally:
        cast("Callable[[str, Any], None]", event.unregister)("numba:compile", listener)
        listener.close()
