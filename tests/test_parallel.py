import warnings

import numpy as np
import pytest

from radar.parallel import blocks, parallel_map


def test_parallel_map_keeps_order():
    assert parallel_map(lambda v: v * v, range(7), workers=3) == [v * v for v in range(7)]


def test_threads_run_under_the_callers_error_state():
    def bad(_):
        return np.sqrt(np.array([-1.0]))

    with np.errstate(invalid="raise"), pytest.raises(FloatingPointError):
        parallel_map(bad, range(4), workers=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(invalid="ignore"):
            parallel_map(bad, range(4), workers=2)



def test_blocks_cover_the_range_once_in_order():
    for n, size in ((10, 4), (3, 8), (8, 8), (0, 2)):
        got = blocks(n, size)
        covered = np.concatenate([np.arange(n)[s] for s in got]) if got else np.arange(0)
        np.testing.assert_array_equal(covered, np.arange(n))
        assert all(s.stop - s.start <= size for s in got)
        assert len(got) == -(-n // size)
