"""Validation of arguments at the public boundary, with messages that name the argument.

Every check raises ``TypeError`` when a value has the wrong kind (a string, ``None``, a
complex or object array, a bool where a count is expected) and ``ValueError`` when it has
the right kind but a wrong value (NaN, a negative count, a wrong shape, a ragged nested
list). Messages read ``"<name> must be <what was expected>; got <what came>"``.
"""

from __future__ import annotations

import numbers
import typing
from typing import Any

import numpy as np

_REAL_KINDS = "iuf"
_KIND_NAMES = {"b": "boolean", "c": "complex", "U": "string", "S": "bytes", "M": "datetime"}


def _describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def real_array(
    name: str,
    value: Any,
    *,
    ndim: int | tuple[int, ...] | None = None,
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
) -> np.ndarray:
    """``value`` as a float64 array of real numbers.

    Args:
        name: Argument name used in messages.
        value: An array-like of real numbers.
        ndim: Allowed number(s) of dimensions.
        shape: Expected shape; ``None`` entries match any length.
        finite: Reject NaN and infinities.

    Returns:
        A new float64 array.

    Raises:
        TypeError: For a string, ``None``, or complex, boolean, string or object entries.
        ValueError: For a ragged nested sequence, a wrong shape or non-finite entries.
    """
    if value is None or isinstance(value, str | bytes):
        raise TypeError(f"{name} must be an array of real numbers; got {_describe(value)}")
    try:
        array = np.asarray(value)
    except ValueError as exc:  # ragged nested sequences
        raise ValueError(
            f"{name} must be a rectangular array of real numbers; got a ragged sequence ({exc})"
        ) from None
    if array.dtype.kind == "O":
        for entry in array.flat:
            if isinstance(entry, bool | np.bool_) or not isinstance(entry, numbers.Real):
                raise TypeError(
                    f"{name} must be an array of real numbers; got an entry {_describe(entry)}"
                )
        array = array.astype(float)
    if array.dtype.kind not in _REAL_KINDS:
        kind = _KIND_NAMES.get(array.dtype.kind, "non-numeric")
        raise TypeError(
            f"{name} must be an array of real numbers; got {kind} entries (dtype {array.dtype})"
        )
    array = np.array(array, dtype=float)
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if array.ndim not in allowed:
            raise ValueError(
                f"{name} must have {' or '.join(map(str, allowed))} dimension(s); got shape "
                f"{array.shape}"
            )
    if shape is not None and (
        array.ndim != len(shape)
        or any(s is not None and s != n for s, n in zip(shape, array.shape, strict=True))
    ):
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape)
        want += ",)" if len(shape) == 1 else ")"
        raise ValueError(f"{name} must have shape {want}; got shape {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        count = int(np.sum(~np.isfinite(array)))
        raise ValueError(f"{name} must be finite; got {count} NaN or infinite entries")
    return array


def floats(name: str, value: Any) -> np.ndarray:
    """``value`` itself if it is a float64 ndarray, else :func:`real_array` of it.

    For hot paths: their own float64 arrays pass without a copy. Not checked for
    finiteness (callers give their own message).

    Raises:
        TypeError: For complex, string, boolean or object entries, ``None`` or a string.
        ValueError: For a ragged nested sequence.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    return real_array(name, value, finite=False)


def integer(
    name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None
) -> int:
    """``value`` as an int (a Python or numpy integer, or an integral float).

    Raises:
        TypeError: For ``None``, a bool, a string or another non-number.
        ValueError: For NaN, infinity, a fraction or a value outside ``[minimum, maximum]``.
    """
    parts = []
    if minimum is not None:
        parts.append(f">= {minimum}")
    if maximum is not None:
        parts.append(f"<= {maximum}")
    bound = "" if not parts else " " + " and ".join(parts)
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be an integer{bound}; got {_describe(value)}")
    if not np.isfinite(value) or int(value) != value:
        raise ValueError(f"{name} must be an integer{bound}; got {value!r}")
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise ValueError(f"{name} must be an integer{bound}; got {value!r}")
    return int(value)


def real_number(
    name: str,
    value: Any,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict: bool = False,
    what: str = "",
) -> float:
    """``value`` as a finite float, optionally in ``[minimum, maximum]`` (open if ``strict``).

    Args:
        name: Argument name used in messages.
        value: A real number.
        minimum: Lower bound.
        maximum: Upper bound.
        strict: Exclude the bounds.
        what: Unit or meaning appended to the expectation (e.g. ``"seconds"``).

    Raises:
        TypeError: For ``None``, a bool, a string or another non-number.
        ValueError: For NaN, infinity or a value out of bounds.
    """
    parts = []
    if minimum is not None:
        parts.append(f"{'>' if strict else '>='} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<' if strict else '<='} {maximum:g}")
    expected = "a finite number" + (" " + " and ".join(parts) if parts else "")
    if what:
        expected += f" ({what})"
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be {expected}; got {_describe(value)}")
    number = float(value)
    bad = not np.isfinite(number)
    if minimum is not None:
        bad |= number <= minimum if strict else number < minimum
    if maximum is not None:
        bad |= number >= maximum if strict else number > maximum
    if bad:
        raise ValueError(f"{name} must be {expected}; got {value!r}")
    return number


def instance(name: str, value: Any, kind: Any) -> Any:
    """Return ``value`` if it is a ``kind``; else raise a TypeError naming ``name``."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else typing.get_args(kind) or (kind,)
        expected = " or ".join(dict.fromkeys(k.__name__ for k in kinds))  # bool | np.bool_
        raise TypeError(f"{name} must be a {expected}; got {_describe(value)}")
    return value
