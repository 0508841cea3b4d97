import numpy as np
import pytest

from radar.beamform import beamform


@pytest.mark.parametrize("workers", [1, 3])
def test_beam_is_the_weighted_sum_over_receivers(workers):
    """Oracle: the sum over receivers as a loop, on one thread or on blocks of chirps."""
    rng = np.random.default_rng(2)
    cube = (rng.standard_normal((4, 70, 5)) + 1j * rng.standard_normal((4, 70, 5))).astype(
        np.complex64)
    w = rng.standard_normal(4) + 1j * rng.standard_normal(4)
    naive = sum(w[k].astype(np.complex64) * cube[k] for k in range(4))
    np.testing.assert_allclose(beamform(cube, w, workers), naive, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(beamform(cube, w, workers), beamform(cube, w))
