"""Which cells a stage-1 search keeps: the best, shared among range blocks, and with the
ground's locus known the best by contrast in range within bands of rate (used by the
keystone and grouped searches, :mod:`radar.candidates` and :mod:`radar.groups`). Axis
order: lists ``(n,)``; planes ``(n_rates, n_columns)`` with columns in range order."""

from __future__ import annotations

import numpy as np

#: range blocks a candidate list is shared among (:func:`spread_top`)
RANGE_BLOCKS = 16
#: bands of rate per Doppler fold (``rate_span / FOLD_BANDS`` wide) that each keep their own
#: best rate per range bin when the ground's locus is known: with one per fold, the alias of
#: the ground's ridge (27 dB over the noise on daa24, two folds away) took every range bin
#: of a 22 dB target nearer than the ground, 1.7-2.9 m/s from it in the same fold (issue 14;
#: a band is 0.8 m/s there; the keystone scores each rate by its contrast before a band
#: keeps its best, :func:`radar.candidates.keystone_candidates`)
FOLD_BANDS = 8
#: guard and reference cells each side of :func:`range_contrast`
CONTRAST_GUARD, CONTRAST_REF = 3, 16


def spread_top(range_m: np.ndarray, value: np.ndarray, k: int,
               span: tuple[float, float]) -> np.ndarray:
    """Indices of ``k`` cells, best first, shared among ``RANGE_BLOCKS`` equal blocks of the
    range ``span``: each block's best ``k / RANGE_BLOCKS`` first, the rest by value.

    A list of the ``k`` best alone is the ground's near its shortest ranges when the platform
    moves (issue 14: on daa24 the 384 stage-1 candidates of a dwell 5 deg below the horizon
    at 100 m were all ground at 150-260 m, 28-33 dB over the noise, and a 22 dB target at
    867 m was not among them); the ground check (:mod:`radar.clutter`) then has every block's
    best to judge. On noise the maxima fall evenly over the blocks, and the list is the best
    ``k`` but for the few cells each block's share trades for its neighbours'."""
    n = value.size
    if n <= k:
        return np.argsort(value)[::-1]
    lo, hi = span
    edges = np.linspace(lo, hi, RANGE_BLOCKS + 1)
    block = np.clip(np.searchsorted(edges, range_m, side="right") - 1, 0, RANGE_BLOCKS - 1)
    order = np.argsort(value)[::-1]
    share = k // RANGE_BLOCKS
    rank = np.empty(n, np.int64)
    # the position of each cell within its block's ranking
    for b in range(RANGE_BLOCKS):
        mine = order[block[order] == b]
        rank[mine] = np.arange(mine.size)
    first = order[rank[order] < share]
    rest = order[rank[order] >= share][: k - first.size]
    chosen = np.concatenate([first, rest])
    return chosen[np.argsort(value[chosen])[::-1]]


def spread_cells(acc: np.ndarray, keep: int) -> tuple[np.ndarray, np.ndarray]:
    """``(rate index, column)`` of ``keep`` cells of ``acc`` (n_rates, n_columns): each of
    ``RANGE_BLOCKS`` equal blocks of columns its best ``keep / RANGE_BLOCKS``, the rest the
    best overall (:func:`spread_top` on a plane)."""
    n_v, cols = acc.shape
    keep = min(keep, acc.size)
    share = keep // RANGE_BLOCKS
    edges = np.linspace(0, cols, RANGE_BLOCKS + 1).astype(int)
    flat = []
    for b0, b1 in zip(edges[:-1], edges[1:], strict=True):
        m = min(share, n_v * (b1 - b0))
        if m:
            idx = np.argpartition(acc[:, b0:b1], -m, axis=None)[-m:]
            vi, ci = np.unravel_index(idx, (n_v, b1 - b0))
            flat.append(vi * cols + ci + b0)
    chosen = np.concatenate(flat) if flat else np.zeros(0, np.int64)
    rest = keep - chosen.size
    if rest > 0:
        best = np.argpartition(acc, -keep, axis=None)[-keep:]
        best = best[np.argsort(acc.ravel()[best])[::-1]]
        chosen = np.concatenate([chosen, best[~np.isin(best, chosen)][:rest]])
    return np.unravel_index(chosen, (n_v, cols))


def range_level(value: np.ndarray, guard: int = CONTRAST_GUARD,
                ref: int = CONTRAST_REF) -> np.ndarray:
    """The mean of each cell's reference cells along the last axis of ``value``
    (..., n_range): ``ref`` each side beyond ``guard`` (fewer at the ends; 1 where there are
    none)."""
    n = value.shape[-1]
    c = np.concatenate([np.zeros(value.shape[:-1] + (1,)),
                        np.cumsum(value, axis=-1, dtype=np.float64)], axis=-1)
    i = np.arange(n)

    def window(a, b):
        a, b = np.clip(a, 0, n), np.clip(b, 0, n)
        return c[..., b] - c[..., a], b - a

    s1, n1 = window(i - guard - ref, i - guard)
    s2, n2 = window(i + guard + 1, i + guard + 1 + ref)
    count = n1 + n2
    return np.where(count > 0, (s1 + s2) / np.maximum(count, 1), 1.0)


def range_contrast(value: np.ndarray) -> np.ndarray:
    """``value`` (..., n_range) over its reference cells' mean in range (:func:`range_level`;
    0 where that is 0): a cell of a stretch of range that is everywhere strong (the ground's
    ridge and its aliases in a fold's band) stands at about 1, a point echo at its SNR over
    its surroundings."""
    return _over(value, range_level(value))


def _over(value: np.ndarray, level: np.ndarray) -> np.ndarray:
    """``value / level``, 0 where ``level`` is 0."""
    return np.where(level > 0, value / np.where(level > 0, level, 1.0), 0.0)


def banded_cells(acc: np.ndarray, rows_per_band: int,
                 keep: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rate index, column, level)`` of ``keep`` cells of ``acc`` (n_rates, n_columns),
    ``acc >= 0``: each band of ``rows_per_band`` rates its best rate per column, ranked by
    :func:`range_contrast` along the band and shared among range blocks
    (:func:`spread_cells`); ``level`` is each cell's reference mean (:func:`range_level`)."""
    n_v, cols = acc.shape
    nb = -(-n_v // rows_per_band)
    padded = np.zeros((nb * rows_per_band, cols), acc.dtype)
    padded[:n_v] = acc
    a3 = padded.reshape(nb, rows_per_band, cols)
    arg = a3.argmax(axis=1)
    best = np.take_along_axis(a3, arg[:, None, :], axis=1)[:, 0]
    level = range_level(best)
    bi, ci = spread_cells(_over(best, level), keep)
    return bi * rows_per_band + arg[bi, ci], ci, level[bi, ci]
