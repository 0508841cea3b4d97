import warnings

import numpy as np
import pytest

from radar.parallel import index_chunks, parallel_map


def test_parallel_map_keeps_order_and_chunks_cover_the_range():
    assert parallel_map(lambda v: v * v, range(7), workers=3) == [v * v for v in range(7)]
    chunks = index_chunks(10, 4)
    np.testing.assert_array_equal(np.concatenate(chunks), np.arange(10))
    assert len(chunks) == 4


def test_threads_run_under_the_callers_error_state():
    def bad(_):
        return np.sqrt(np.array([-1.0]))

    with np.errstate(invalid="raise"), pytest.raises(FloatingPointError):
        parallel_map(bad, range(4), workers=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(invalid="ignore"):
            parallel_map(bad, range(4), workers=2)
