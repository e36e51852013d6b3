"""Progress bars for long work, from tqdm (an optional dependency: without it, no bar).

>>> from pamix.progress import progress
>>> sum(progress(range(3), desc="demo", disable=True))
3

``pamix.scaling`` can switch its hand-written bar to this::

    for b, st in progress(sizes, desc="scaling", disable=not show):
        ...
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

__all__ = ["progress", "bar"]

T = TypeVar("T")


class _NullBar:
    """What :func:`bar` returns when there is no bar: every call does nothing."""

    def __init__(self, iterable: Iterable[Any] | None = None) -> None:
        self._it = iterable

    def __iter__(self) -> Iterator[Any]:
        return iter(self._it if self._it is not None else ())

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def set_description_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> _NullBar:
        return self

    def __exit__(self, *exc: Any) -> None:
        pass


def _tqdm() -> Any:
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm


def bar(total: int | None = None, desc: str = "", disable: bool | None = None, **kw: Any) -> Any:
    """A tqdm bar on stderr (``update(n)``, ``set_postfix_str``, ``close``, context manager).

    ``disable=None`` (default) shows it only when stderr is a terminal; ``True`` never.
    Without tqdm installed a do-nothing bar is returned.
    """
    tq = _tqdm()
    if tq is None or disable is True or (disable is None and not sys.stderr.isatty()):
        return _NullBar()
    return tq(total=total, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True, **kw)


def progress(
    iterable: Iterable[T], total: int | None = None, desc: str = "", disable: bool | None = None
) -> Iterable[T]:
    """Iterate over ``iterable`` with a progress bar (see :func:`bar` for ``disable``)."""
    tq = _tqdm()
    if tq is None or disable is True or (disable is None and not sys.stderr.isatty()):
        return iterable
    return tq(iterable, total=total, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True)
