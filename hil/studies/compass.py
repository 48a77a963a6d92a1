"""A parallel compass search (a coordinate pattern search): from a point, try one step up and
one step down along every coordinate at once, move to the best if it beats the point, else
halve every step; stop when the budget is spent or no step is left. Then
:func:`revert_unneeded` puts back every start value the result does not need.

It is the local stage after ``hil tune``'s differential evolution. At the budgets the matrix
affords (a few hundred candidates over 20 values) evolution's trial points differ from the
start in most coordinates at once, so near a good calibration they almost never beat it; a
single value moved by a small step often does (that is how the calibration's values were
found by hand, one sweep at a time). Pure: the caller evaluates the points."""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence

__all__ = ["compass_search", "revert_unneeded"]


def compass_search(evaluate: Callable[[list[list[float]]], list[float]],
                   x0: Sequence[float], f0: float, bounds: Sequence[tuple[float, float]],
                   budget: int, key: Callable[[list[float]], Hashable] | None = None,
                   first_step: float = 0.25, least_step: float = 1e-3
                   ) -> tuple[list[float], float]:
    """The best point found and its value (lower is better), from ``x0`` whose value is
    ``f0``, within ``bounds``, evaluating at most ``budget`` points (``evaluate`` takes a
    batch). ``key`` names the point a value really depends on (a calibration's integers):
    points with a key already tried are not evaluated again. Steps start at ``first_step``
    of each range and end below ``least_step`` of it."""
    x, fx = list(x0), f0
    steps = [first_step * (hi - lo) for lo, hi in bounds]
    tried = {_key(key, x)}
    used = 0
    while used < budget and any(s >= least_step * (hi - lo)
                                for s, (lo, hi) in zip(steps, bounds, strict=True)):
        batch = []
        for i, (lo, hi) in enumerate(bounds):
            for direction in (1.0, -1.0):
                y = list(x)
                y[i] = min(max(x[i] + direction * steps[i], lo), hi)
                k = _key(key, y)
                if k not in tried:
                    tried.add(k)
                    batch.append(y)
        batch = batch[:budget - used]
        values = evaluate(batch) if batch else []
        used += len(batch)
        best = min(range(len(batch)), key=values.__getitem__, default=None)
        if best is not None and values[best] < fx:
            x, fx = batch[best], values[best]
        else:
            steps = [s * 0.5 for s in steps]
    return x, fx


def _key(key: Callable[[list[float]], Hashable] | None, x: list[float]) -> Hashable:
    return key(x) if key is not None else tuple(x)


def revert_unneeded(evaluate: Callable[[list[list[float]]], list[float]],
                    x: Sequence[float], fx: float, start: Sequence[float],
                    key: Callable[[list[float]], Hashable] | None = None
                    ) -> tuple[list[float], float, int]:
    """``x`` with every coordinate that differs from ``start`` and does not pay put back to
    ``start``'s value, its value, and the points evaluated. A search's path leaves values
    moved that a later move made useless; each round tries putting back each moved value
    alone and keeps the best of those that score no worse (ties go to ``start``), until
    none does. A shipped value then differs from the one it replaces only where that pays."""
    x, used = list(x), 0
    while True:
        here = _key(key, x)
        batch = [y for y in ([*x[:i], s, *x[i + 1:]] for i, s in enumerate(start))
                 if _key(key, y) != here]
        values = evaluate(batch) if batch else []
        used += len(batch)
        best = min(range(len(batch)), key=values.__getitem__, default=None)
        if best is None or values[best] > fx:
            return x, fx, used
        x, fx = batch[best], values[best]
