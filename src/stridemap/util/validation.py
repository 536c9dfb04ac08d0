"""Validation of user input: real numbers and vectors of real numbers, without silent coercion.

A value is a *real number* when it is an ``int`` or ``float`` (or a NumPy integer or
floating-point scalar, or a 0-d array of one), and not a ``bool``: ``True`` is not
1.0, the string ``"1.5"`` is not 1.5, and a complex number is not real, even where
``float()`` or ``numpy.asarray(..., float)`` would convert them. A *real vector* is a
1-D sequence (list, tuple, NumPy array) of real numbers of a given length; a
``(2, 2)`` array is not a state of four values. Every failure is a ``ValueError``
that names the argument.

Example
-------
>>> from stridemap.util.validation import check_real, real_vector
>>> check_real("m", 2)
2.0
>>> real_vector("x", [1, 2.5], 2)
array([1. , 2.5])
>>> real_vector("x", [[1.0, 2.0], [3.0, 4.0]], 4)
Traceback (most recent call last):
...
ValueError: x must be a 1-D sequence of 4 numbers, got an array of shape (2, 2)
>>> check_real("m", True)
Traceback (most recent call last):
...
ValueError: parameter 'm' must be a real number, got True (bool)
"""
from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["is_real", "check_real", "check_int", "real_vector", "distinct_names"]


def is_real(value) -> bool:
    """True for a real number: int, float, NumPy integer/float scalar or 0-d array; not bool."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def _describe(value) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def check_real(name: str, value, *, positive=False, nonnegative=False, what="parameter"):
    """``float(value)`` of a real number, or a ``ValueError`` naming ``what`` ``name`` and the allowed range."""
    label = f"{what} {name!r}" if what else name
    if not is_real(value):
        raise ValueError(f"{label} must be a real number, got {_describe(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise ValueError(f"{label} must be finite, got an integer too large for a float") from None
    if not math.isfinite(v):
        raise ValueError(f"{label} must be finite, got {v!r}")
    if positive and not v > 0:
        raise ValueError(f"{label} must be > 0, got {v!r}")
    if nonnegative and not v >= 0:
        raise ValueError(f"{label} must be >= 0, got {v!r}")
    return v


def check_int(name: str, value, *, minimum: int | None = None) -> int:
    """``int(value)`` of an integer (int or NumPy integer, not bool), at least ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {_describe(value)}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    return v


def real_vector(name: str, value, size: int, *, labels=None, scalar_ok: bool = False) -> np.ndarray:
    """A fresh 1-D float array of ``size`` real numbers, or a ``ValueError`` naming ``name``.

    ``labels`` (optional) name the entries in the error message; ``scalar_ok`` accepts a
    single number for a vector of length one. Finiteness and ranges are left to the
    caller (its message can say which entry and what range).
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        if value.ndim == 1 and value.size == size:   # the common case: no message to build
            return np.array(value, dtype=float)
        arr = value
    elif type(value) in (list, tuple) and all(type(e) is float or type(e) is int for e in value):
        try:
            arr = np.array(value, dtype=float)   # the common case, fast (bool is not of type int)
        except OverflowError:   # an int too large for a float
            raise ValueError(f"{name} must hold finite numbers, got {value!r}") from None
        if arr.ndim == 1 and arr.size == size:
            return arr
    else:
        arr = None
    what = f"{size} number{'s' if size != 1 else ''}"
    if labels:
        what += f" ({', '.join(labels)})"
    if arr is None:
        if isinstance(value, (str, bytes)):
            raise ValueError(f"{name} must be a 1-D sequence of {what}, got the string {value!r}")
        try:
            obj = np.asarray(value, dtype=object)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be a 1-D sequence of {what}, got {_describe(value)}: {exc}") from None
        if obj.ndim > 1:
            raise ValueError(f"{name} must be a 1-D sequence of {what}, got an array of shape {obj.shape}")
        for e in obj.flat:
            if not is_real(e):
                raise ValueError(f"{name} must be a 1-D sequence of {what}; "
                                 f"{_describe(e)} is not a real number")
        try:
            arr = obj.astype(float)
        except OverflowError:
            raise ValueError(f"{name} must hold finite numbers, got {value!r}") from None
    if arr.ndim == 0:
        if not (scalar_ok and size == 1):
            raise ValueError(f"{name} must be a 1-D sequence of {what}, got the scalar {arr.item()!r}")
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D sequence of {what}, got an array of shape {arr.shape}")
    if arr.size != size:
        raise ValueError(f"{name} needs {what}, got {arr.size}")
    return np.array(arr, dtype=float)


def distinct_names(what: str, names) -> tuple:
    """``names`` as a tuple of distinct strings; a single string is one name, not its letters.

    >>> distinct_names("parameter names", "V_nom")
    ('V_nom',)
    >>> distinct_names("parameter names", ("k", "k"))
    Traceback (most recent call last):
    ...
    ValueError: parameter names must be distinct, got ('k', 'k')
    """
    if isinstance(names, str):
        return (names,)
    try:
        out = tuple(names)
    except TypeError:
        raise ValueError(f"{what} must be a name or a sequence of names, got {names!r}") from None
    bad = [n for n in out if not isinstance(n, str)]
    if bad:
        raise ValueError(f"{what} must be strings, got {bad}")
    if len(set(out)) != len(out):
        raise ValueError(f"{what} must be distinct, got {out}")
    return out
