"""Scalar and array maths for the two-area model's equations (``ops`` picks the functions):
the two-area plant is not compiled yet, so its machines run on Python floats (one
trajectory) or numpy arrays (``twoarea.batch``, over lanes) through these namespaces."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class ScalarOps:
    """Scalar maths for one trajectory (fast on Python floats)."""

    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    sqrt = staticmethod(math.sqrt)
    atan2 = staticmethod(math.atan2)
    cplx = complex  # re + j im

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return a if cond else b

    @staticmethod
    def clip(x: float, lo: float, hi: float) -> float:
        return lo if x < lo else hi if x > hi else x


class ArrayOps:
    """Array maths for a batch of trajectories (one numpy pass)."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    atan2 = staticmethod(np.arctan2)
    where = staticmethod(np.where)
    clip = staticmethod(np.clip)

    @staticmethod
    def cplx(re: Any, im: Any) -> Any:
        return re + 1j * im
