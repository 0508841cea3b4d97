import numpy as np
import pytest

from radar.spectral import centred_fft


@pytest.mark.parametrize("n,origin,n_fft", [(16, 8, 64), (15, 3, 15), (10, 0, 40)])
def test_centred_fft_is_the_dtft_about_its_origin(n, origin, n_fft):
    rng = np.random.default_rng(n)
    x = (rng.standard_normal((3, n)) + 1j * rng.standard_normal((3, n))).astype(np.complex64)
    k = np.arange(n_fft)
    naive = np.exp(-2j * np.pi * np.outer(k, np.arange(n) - origin) / n_fft) @ x.T
    np.testing.assert_allclose(centred_fft(x, origin, n_fft), naive.T, rtol=1e-4, atol=1e-4)
    wrapped = centred_fft(x, origin, n_fft, wrap=5)
    np.testing.assert_allclose(wrapped[:, n_fft:], naive.T[:, :5], rtol=1e-4, atol=1e-4)
    # rows split over threads: the same bits
    np.testing.assert_array_equal(centred_fft(x, origin, n_fft, workers=2, wrap=5), wrapped)
