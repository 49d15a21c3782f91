"""The decorators that compile numeric kernels with numba (a declared dependency), cached on disk: the wire
fits of remodel_tactile and the sphere checks of remodel_grasp use them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from numba import njit

F = TypeVar("F", bound=Callable[..., Any])


def compiled(func: F) -> F:
    """Compile in nopython mode, without the GIL, cached beside the source."""
    return njit(cache=True, nogil=True)(func)  # type: ignore[return-value]


def compiled_fast(func: F) -> F:
    """As :func:`compiled`, allowing the reassociation that vectorises sums (results change in the last
    bits); infinities and NaN keep their meaning."""
    return njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})(func)  # type: ignore[return-value]


def compiled_inline(func: F) -> F:
    """As :func:`compiled`, inlined into its compiled callers: for small helpers in hot loops, where the
    call itself (reference counts on every array passed) costs more than the body."""
    return njit(cache=True, nogil=True, inline="always")(func)  # type: ignore[return-value]
