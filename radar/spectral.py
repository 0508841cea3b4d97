"""Spectral helpers shared by the search stages."""

from __future__ import annotations

import numpy as np
import scipy.fft


def centred_fft(x: np.ndarray, origin: int, n_fft: int, workers: int = 1,
                wrap: int = 0) -> np.ndarray:
    """Zero-padded FFT over the last axis with the time origin at sample ``origin``.

    ``X[k] = sum_n x[n] exp(-j 2 pi k (n - origin) / n_fft)``: the samples from ``origin`` on
    go to the front of the padded buffer and the earlier ones wrap to its end, so no phase
    ramp is needed afterwards. ``wrap`` more bins repeat ``X[0..wrap-1]`` at the end (for
    windows that run past the last bin); the result has ``n_fft + wrap`` bins.
    """
    n = x.shape[-1]
    buf = np.zeros(x.shape[:-1] + (n_fft + wrap,), np.complex64)
    buf[..., :n - origin] = x[..., origin:]
    buf[..., n_fft - origin:n_fft] = x[..., :origin]
    head = buf[..., :n_fft]
    out = scipy.fft.fft(head, axis=-1, workers=workers, overwrite_x=True)
    if not np.shares_memory(out, head):  # pocketfft works in place; keep correct if not
        head[...] = out
    buf[..., n_fft:] = buf[..., :wrap]
    return buf
