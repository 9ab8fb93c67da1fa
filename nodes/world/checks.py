"""Checks of the plain values the models take from outside (a pose, an inflow event, a camera):
a finite number, a finite vector. A failure raises ``error`` with one message that names the
value (``what``) and the reason."""

from __future__ import annotations

import math

import numpy as np


def number(value, what: str, error: type[Exception] = ValueError) -> float:
    """A finite float, or ``error`` naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{what}: expected a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise error(f"{what}: must be finite (got {value})")
    return value


def vector(value, n: int, what: str, error: type[Exception] = ValueError) -> np.ndarray:
    """A finite float64 vector of shape (n,), or ``error`` naming ``what``."""
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{what}: expected {n} numbers") from None
    if v.shape != (n,):
        raise error(f"{what}: expected {n} numbers, got shape {v.shape}")
    # A few numbers (one inflow event, one pose): Python's isfinite over the list costs less
    # than numpy's ufunc and reduction calls.
    if not all(map(math.isfinite, v.tolist())):
        raise error(f"{what}: must be finite (got {v.tolist()})")
    return v


_COUNTS = {3: "three", 6: "six"}


def comma_vector(text: str, names: str, what: str) -> np.ndarray:
    """A parameter written as comma-separated numbers (``names``: ``"x,y,z"``, metres) as a
    finite float64 vector, or ValueError naming ``what`` and the form it should have."""
    n = len(names.split(","))
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != n or not all(map(math.isfinite, values)):
        raise ValueError(f"{what}: {text!r} is not {_COUNTS.get(n, n)} numbers {names} (m)")
    return np.array(values)
