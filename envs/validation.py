"""The one test of "a finite real number" that every config and scenario check goes through.

``bool`` is a subclass of ``int`` in Python, so ``isinstance(True, int)`` holds and ``true`` in a
JSON file would otherwise become 1.0; ``math.isfinite`` raises on integers beyond float's range.
"""

from __future__ import annotations

import math

import numpy as np


def is_real_number(value: object) -> bool:
    """Whether ``value`` is a finite int or float (numpy's too) and not a bool."""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond float's range
        return False
