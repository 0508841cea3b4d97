"""Spectral helpers shared by the search stages."""

from __future__ import annotations

import numpy as np
import scipy.fft

from radar.parallel import blocks, parallel_map

#: rows per task of :func:`centred_fft`
_BLOCK_ROWS = 64


def centred_fft(x: np.ndarray, origin: int, n_fft: int, workers: int | None = 1,
                wrap: int = 0) -> np.ndarray:
    """Zero-padded FFT over the last axis with the time origin at sample ``origin``.

    ``X[k] = sum_n x[n] exp(-j 2 pi k (n - origin) / n_fft)``: the samples from ``origin`` on
    go to the front of the padded buffer and the earlier ones wrap to its end, so no phase
    ramp is needed afterwards. ``wrap`` more bins repeat ``X[0..wrap-1]`` at the end (for
    windows that run past the last bin); the result has ``n_fft + wrap`` bins. ``x`` of rank
    2 or more is split into blocks of ``_BLOCK_ROWS`` rows, filled and transformed on
    ``workers`` threads (None: all cores); the blocks do not depend on ``workers``.
    """
    n = x.shape[-1]
    buf = np.empty(x.shape[:-1] + (n_fft + wrap,), np.complex64)

    def rows(sl: slice) -> None:
        b = buf[sl]
        b[..., :n - origin] = x[sl][..., origin:]
        b[..., n - origin:n_fft - origin] = 0
        b[..., n_fft - origin:n_fft] = x[sl][..., :origin]
        head = b[..., :n_fft]
        out = scipy.fft.fft(head, axis=-1, workers=1, overwrite_x=True)
        if not np.shares_memory(out, head):  # pocketfft works in place; keep correct if not
            head[...] = out
        b[..., n_fft:] = b[..., :wrap]

    if x.ndim >= 2:
        parallel_map(rows, blocks(x.shape[0], _BLOCK_ROWS), workers)
    else:
        rows(slice(None))
    return buf
