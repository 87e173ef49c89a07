"""Progress bars that show on a terminal and stay silent when piped.

Every long loop (render passes, stack assembly) goes through :func:`progress`
so that ``--quiet`` and ``--json`` (which set :data:`QUIET`) silence them all.
"""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")

#: Set by the CLI for ``--quiet`` / ``--json``.
QUIET = False


def enabled() -> bool:
    """True when a progress bar should be drawn (stderr is a terminal, not quiet)."""
    return not QUIET and sys.stderr.isatty()


def progress(iterable: Iterable[T], *, total: int | None = None, desc: str = "") -> Iterator[T]:
    """Wrap *iterable* in a tqdm bar on a terminal; a plain iterator otherwise."""
    if not enabled():
        return iter(iterable)
    from tqdm import tqdm
    return iter(tqdm(iterable, total=total, desc=desc, file=sys.stderr, leave=False))


class _NullBar:
    def update(self, n: int = 1) -> None:  # noqa: D401 - trivial
        pass

    def set_postfix_str(self, s: str) -> None:
        pass


@contextmanager
def bar(total: int | None = None, desc: str = "", unit: str = "it"):
    """A manual progress bar (``with bar(total) as b: b.update(k)``)."""
    if not enabled():
        yield _NullBar()
        return
    from tqdm import tqdm
    with tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False) as b:
        yield b
