"""Evaluating ring polynomials with numpy: :class:`PolyEvaluator` (many polynomials at once, each distinct
monomial once) and the term tables of a :class:`~hapticgen.model.dynamics.Quantity` behind
:func:`weighted_evaluator` (``sum_k w_k X_k`` at any weights) and :func:`stacked_evaluator` (every parameter's
``X_k`` side by side, for the regressor), built once per quantity and shared (:func:`term_table`).
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .dynamics import Dynamics, Quantity

__all__ = ["PolyEvaluator", "flatten", "row_classes", "term_table", "weighted_evaluator", "stacked_evaluator"]


def row_classes(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Equal rows of a non-negative integer matrix ``X`` (T, m): ``(first, inverse)`` with ``X[first]`` the
    distinct rows (in a fixed order) and ``X[first][inverse] == X``.

    Rows are packed into one integer key per row (column ``j`` in ``bit_length(max X[:, j])`` bits) when the
    widths fit in 62 bits, else compared as raw bytes; either way one 1-D sort instead of ``np.unique``'s
    row-wise lexicographic one.
    """
    if not X.size:
        return np.zeros(0, dtype=np.int64), np.zeros(X.shape[0], dtype=np.int64)
    widths = [max(1, int(m).bit_length()) for m in X.max(axis=0)]
    if sum(widths) <= 62 and X.min() >= 0:
        shifts = np.concatenate(([0], np.cumsum(widths[:-1]))).astype(np.int64)
        key = (X.astype(np.int64) << shifts).sum(axis=1)
    else:
        Xc = np.ascontiguousarray(X, dtype=np.int64)
        key = Xc.view(np.dtype((np.void, Xc.dtype.itemsize * Xc.shape[1]))).ravel()
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    return first.astype(np.int64), inverse.reshape(-1).astype(np.int64)


def _term_arrays(polys: list, ngens: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every term of ``polys``: exponent rows (T, ngens), float coefficients (T,), and the index of its polynomial."""
    E, c, idx = [], [], []
    for e, p in enumerate(polys):
        for mono, coef in p.terms():
            E.append(mono)
            c.append(int(coef.numerator) / int(coef.denominator))
            idx.append(e)
    return (np.array(E, dtype=np.int64).reshape(-1, ngens), np.array(c, dtype=float),
            np.array(idx, dtype=np.int64))


class _TermTable:
    """Every term of a :class:`Quantity` as arrays, built once and shared by all weightings.

    Rows ``t`` hold the monomial exponents ``E[t]`` (over the ring generators), the float
    coefficient ``coef[t]``, the flat entry ``entry[t]`` and the position ``param[t]`` of the
    term's parameter in ``symbols``.  ``merged`` maps each row to its (entry, monomial) class, so
    that ``sum_k w_k X_k`` is one ``bincount``.
    """

    def __init__(self, quantity: Quantity, ngens: int) -> None:
        self.symbols = list(quantity.terms)
        self.shape = ()
        parts = []
        for X in quantity.terms.values():
            flat, self.shape = flatten(X)
            parts.append(_term_arrays(flat, ngens))
        self.size = int(np.prod(self.shape)) if self.shape else 1
        self.E = np.concatenate([E for E, _, _ in parts]) if parts else np.zeros((0, ngens), dtype=np.int64)
        self.coef = np.concatenate([c for _, c, _ in parts]) if parts else np.zeros(0)
        self.entry = np.concatenate([e for _, _, e in parts]) if parts else np.zeros(0, dtype=np.int64)
        self.param = np.repeat(np.arange(len(parts), dtype=np.int64), [len(c) for _, c, _ in parts])
        keys = np.column_stack([self.entry, self.E])
        first, self.merged = row_classes(keys)
        self.keys_entry, self.keys_E = keys[first, 0], keys[first, 1:]

    def weighted(self, weights: dict, ngens: int) -> PolyEvaluator:
        """Evaluator of ``sum_k w_k X_k`` (the term without a parameter, if any, has weight 1)."""
        w = np.array([1.0 if s is None else float(weights.get(s, 0.0)) for s in self.symbols])
        c = np.bincount(self.merged, weights=self.coef * w[self.param] if self.coef.size else None,
                        minlength=len(self.keys_entry))
        keep = c != 0
        return PolyEvaluator.from_arrays(self.keys_E[keep], c[keep], self.keys_entry[keep], self.size,
                                         self.shape, ngens)


_TABLES: dict = {}


def term_table(quantity: Quantity, ngens: int) -> _TermTable:
    """The (cached) :class:`_TermTable` of ``quantity``; dropped with the quantity."""
    key = id(quantity)
    hit = _TABLES.get(key)
    if hit is not None and hit[0]() is quantity:
        return hit[1]
    table = _TermTable(quantity, ngens)
    _TABLES[key] = (weakref.ref(quantity, lambda _ref, key=key: _TABLES.pop(key, None)), table)
    return table


def weighted_evaluator(dyn: Dynamics, quantity: Quantity, weights: dict) -> PolyEvaluator:
    """Evaluator of ``sum_k w_k X_k`` over a Quantity's terms (shape of the quantity)."""
    ngens = len(dyn.ring.symbols)
    return term_table(quantity, ngens).weighted(weights, ngens)


def stacked_evaluator(dyn: Dynamics, quantities: list, symbols: list, shape: tuple) -> PolyEvaluator:
    """Evaluator of the terms ``X_k`` of ``symbols`` (rows) for each quantity (next axis), unweighted.

    The output has ``shape = (len(symbols), len(quantities)) + entry shape`` flattened in that order
    (``len(quantities)`` may be omitted from ``shape`` when it is 1).
    """
    ngens = len(dyn.ring.symbols)
    E, c, idx = [np.zeros((0, ngens), dtype=np.int64)], [np.zeros(0)], [np.zeros(0, dtype=np.int64)]
    nq = len(quantities)
    for qi, quantity in enumerate(quantities):
        t = term_table(quantity, ngens)
        pos = {s: i for i, s in enumerate(t.symbols)}
        for si, s in enumerate(symbols):
            if s in pos:
                rows = t.param == pos[s]
                E.append(t.E[rows])
                c.append(t.coef[rows])
                idx.append(t.entry[rows] + (si * nq + qi) * t.size)
    return PolyEvaluator.from_arrays(np.concatenate(E), np.concatenate(c), np.concatenate(idx),
                                     int(np.prod(shape)), shape, ngens)


class PolyEvaluator:
    """Evaluate many ring polynomials at once with numpy (no code generation).

    ``value_e = sum_t c_t prod_g x_g ** E_tg`` for every entry e: each distinct monomial is evaluated once
    (one power table of the generators, one product per used generator), then every term is its coefficient
    times its monomial, summed per entry by one ``bincount``.
    """

    def __init__(self, polys: list, ngens: int, shape: tuple) -> None:
        self._setup(*_term_arrays(polys, ngens), len(polys), shape)

    @classmethod
    def from_arrays(cls, E: np.ndarray, c: np.ndarray, idx: np.ndarray, size: int, shape: tuple,
                    ngens: int) -> PolyEvaluator:
        """An evaluator from exponent rows ``E`` (T, ngens), coefficients ``c`` and flat entries ``idx``."""
        self = cls.__new__(cls)
        self._setup(np.asarray(E, dtype=np.int64).reshape(-1, ngens), np.asarray(c, dtype=float),
                    np.asarray(idx, dtype=np.int64), size, shape)
        return self

    def _setup(self, E, c, idx, size, shape):
        self.c, self.idx, self.size, self.shape = c, idx, size, shape
        # each distinct monomial is evaluated once (the delta's dM/dq: 70,551 terms, 8,343 monomials)
        first, self._mono = row_classes(E)
        monos = E[first]
        self._cols = [g for g in range(E.shape[1]) if monos.size and monos[:, g].any()]
        self._colarr = np.array(self._cols, dtype=np.int64)
        self._kmax = int(monos.max()) if monos.size else 0
        # flat indices into the power table of every used generator: row j of the table is x_g ** k
        self._Ecols = [np.ascontiguousarray(monos[:, g]) + j * (self._kmax + 1) for j, g in enumerate(self._cols)]
        self._nmono = len(first)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.c.size:
            return np.zeros(self.shape)
        # one table of x_g ** k for all used generators (cheaper than a float power per term)
        table = np.empty((len(self._cols), self._kmax + 1))
        table[:, 0] = 1.0
        table[:, 1:] = np.asarray(x, dtype=float)[self._colarr, None]
        table = np.cumprod(table, axis=1).ravel()
        values = np.ones(self._nmono)
        for e in self._Ecols:
            values *= table[e]
        terms = self.c * values[self._mono]
        return np.bincount(self.idx, weights=terms, minlength=self.size).reshape(self.shape)


def flatten(X: list) -> tuple[list, tuple]:
    """A matrix (list of rows) or vector of ring elements -> ``(flat list, shape)``."""
    if isinstance(X[0], list):
        return [x for row in X for x in row], (len(X), len(X[0]))
    return list(X), (len(X),)
