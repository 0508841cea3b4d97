"""Shared radar fixes for the tracker and scheduler tests: a target's exact range, rate and
direction as a :class:`radar.RangeFix` and :class:`radar.DoaFix` would carry them."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from fusion.models import OwnshipState, hx_bearing, hx_range_rate


def fix_of(x, own: OwnshipState, dr: float = 0.0, dv: float = 0.0, std: float = 0.3):
    """The range fix of state ``x`` seen from ``own``, off by ``dr`` m and ``dv`` m/s."""
    r, v = hx_range_rate(x, own)
    return SimpleNamespace(detected=True, range=r + dr, range_rate=v + dv, range_std=std,
                           range_rate_std=0.05)


def doa_of(x, own: OwnshipState, daz: float = 0.0, sigma: float = 0.01):
    """The DoA fix of state ``x`` seen from ``own``, ``daz`` rad off in azimuth."""
    az, el = hx_bearing(x, own)
    return SimpleNamespace(az=az + daz, el=el, cov=np.eye(2) * sigma**2)
