"""Bisection in log scale for a stability boundary (the largest stable stiffness, the smallest stable mass)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def log_bisection(stable: Callable[[float], bool], lo: float, hi: float, iterations: int,
                  stable_below: bool = True) -> float:
    """The boundary of ``stable`` on ``[lo, hi]``, bisected in ``log x``, assuming one boundary.

    Parameters
    ----------
    stable : callable
        ``stable(x) -> bool``.
    lo, hi : float
        The search interval (``0 < lo < hi``).
    iterations : int
        Bisection steps after the end points.
    stable_below : bool
        ``True``: stable for small ``x`` (a wall stiffness): returns ``lo`` if even ``lo`` is unstable,
        ``hi`` if ``hi`` is stable, else the largest ``x`` found stable.  ``False``: stable for large ``x``
        (a tool mass): returns ``hi`` if even ``hi`` is unstable, ``lo`` if ``lo`` is stable, else the
        smallest ``x`` found stable.

    Returns
    -------
    float
    """
    first, second = (lo, hi) if stable_below else (hi, lo)
    if not stable(first):
        return float(first)
    if stable(second):
        return float(second)
    a, b = np.log(lo), np.log(hi)
    for _ in range(iterations):
        mid = 0.5 * (a + b)
        if stable(np.exp(mid)) == stable_below:
            a = mid
        else:
            b = mid
    return float(np.exp(a if stable_below else b))
