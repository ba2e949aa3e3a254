"""The checks of config fields: "a finite real number", "an integer of at least n", "positive".

``bool`` is a subclass of ``int`` in Python, so ``isinstance(True, int)`` holds and ``true`` in a
JSON file would otherwise become 1.0; ``math.isfinite`` raises on integers beyond float's range.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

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


def require_integers(owner: object, names: tuple[str, ...], least: int) -> None:
    """Raise ``ValueError`` naming ``Owner.field`` unless each field of ``owner`` in ``names``
    is an int (not a bool) of at least ``least``."""
    for name in names:
        value = getattr(owner, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < least:
            raise ValueError(
                f"{type(owner).__name__}.{name} must be an integer >= {least}, got {value!r}"
            )


def require(owner: object, name: str, ok: bool | Callable[[Any], bool], what: str) -> None:
    """Raise ``ValueError`` naming ``Owner.field`` unless ``ok`` holds: a bool, or a predicate
    applied to the field's value when that is a real number (:func:`is_real_number`)."""
    value = getattr(owner, name)
    if callable(ok):
        ok = is_real_number(value) and ok(value)
    if not ok:
        raise ValueError(f"{type(owner).__name__}.{name} must be {what}, got {value!r}")


def require_positive(owner: object, *names: str) -> None:
    """:func:`require` that each field of ``owner`` in ``names`` is a positive real number."""
    for name in names:
        require(owner, name, lambda value: value > 0, "a positive number")
