"""The argument checks every layer uses: the exact messages users read, and the values returned.

Every public function reports bad input through these helpers (``TypeError``/``ValueError``
naming the argument, what was expected and what came), so their wording is behaviour.
"""

import re

import numpy as np
import pytest

from drake_dmp.model import checks


def _message(error, call):
    with pytest.raises(error) as info:
        call()
    return str(info.value)


def test_long_values_are_cut_to_sixty_characters():
    sixty = "x" * 58  # repr adds the quotes: exactly 60 characters, kept whole
    assert _message(TypeError, lambda: checks.integer("n", sixty)) == (
        f"n must be an integer; got str '{sixty}'"
    )
    longer = "y" * 59  # 61 characters: the first 57 and an ellipsis
    assert _message(TypeError, lambda: checks.integer("n", longer)) == (
        f"n must be an integer; got str {repr(longer)[:57]}..."
    )


def test_instance_names_every_accepted_type():
    assert checks.instance("x", 3, int) == 3
    message = _message(TypeError, lambda: checks.instance("x", "a", int | float))
    assert message == "x must be a int or float; got str 'a'"
    message = _message(TypeError, lambda: checks.instance("x", "a", (int, bytes)))
    assert message == "x must be a int or bytes; got str 'a'"


def test_integer_with_a_maximum_names_both_bounds():
    assert checks.integer("n", 7.0, minimum=1, maximum=7) == 7
    assert _message(ValueError, lambda: checks.integer("n", 8, minimum=1, maximum=7)) == (
        "n must be an integer >= 1 and <= 7; got 8"
    )
    assert _message(ValueError, lambda: checks.integer("n", 8, maximum=7)) == (
        "n must be an integer <= 7; got 8"
    )


def test_integer_without_a_minimum_names_no_bound():
    assert checks.integer("n", 4.0) == 4
    assert _message(ValueError, lambda: checks.integer("n", 2.5)) == "n must be an integer; got 2.5"
    assert _message(ValueError, lambda: checks.integer("n", 0, minimum=1)) == (
        "n must be an integer >= 1; got 0"
    )


REAL = "a must be an array of real numbers; got "


@pytest.mark.parametrize(
    ("value", "kwargs", "message"),
    [
        (np.array([1.0, True], dtype=object), {}, REAL + "an entry bool True"),
        (np.array([1 + 2j]), {}, REAL + "complex entries (dtype complex128)"),
        (np.array(["1"]), {}, REAL + "string entries (dtype <U1)"),
        (np.array([np.timedelta64(1, "s")]), {}, REAL + "non-numeric entries (dtype timedelta64[s])"),  # noqa: E501
    ],
)  # fmt: skip
def test_real_array_type_errors(value, kwargs, message):
    assert _message(TypeError, lambda: checks.real_array("a", value, **kwargs)) == message


@pytest.mark.parametrize(
    ("value", "kwargs", "message"),
    [
        (np.zeros((2, 2)), {"ndim": 1}, "a must have 1 dimension(s); got shape (2, 2)"),
        (np.zeros(3), {"ndim": (2, 3)}, "a must have 2 or 3 dimension(s); got shape (3,)"),
        (np.zeros((2, 3)), {"shape": (None, 2)}, "a must have shape (any, 2); got shape (2, 3)"),
        (np.zeros(2), {"shape": (3,)}, "a must have shape (3,); got shape (2,)"),
        ([1.0, np.nan, np.inf], {}, "a must be finite; got 2 NaN or infinite entries"),
    ],
)
def test_real_array_value_errors(value, kwargs, message):
    assert _message(ValueError, lambda: checks.real_array("a", value, **kwargs)) == message


def test_real_array_returns_a_float_copy():
    given = [1, 2, 3]
    out = checks.real_array("a", given, ndim=(1, 2), shape=(3,))
    assert out.dtype == float
    objects = np.array([1, 2.5], dtype=object)
    np.testing.assert_array_equal(checks.real_array("a", objects), [1.0, 2.5])
    assert checks.real_array("a", objects).dtype == float
    source = np.arange(3.0)
    out = checks.real_array("a", source)
    out[0] = 9.0
    assert source[0] == 0.0  # a new array
    assert np.isnan(checks.real_array("a", [np.nan], finite=False)[0])


@pytest.mark.parametrize(
    ("kwargs", "bad", "good", "expected"),
    [
        ({"maximum": 2.0}, 2.5, 2.0, "a finite number <= 2"),
        ({"maximum": 2.0, "strict": True}, 2.0, 1.9, "a finite number < 2"),
        ({"minimum": 0.0, "maximum": 1.0, "strict": True}, 1.0, 0.5, "a finite number > 0 and < 1"),
        ({"minimum": 0.0, "what": "seconds"}, -1.0, 0.0, "a finite number >= 0 (seconds)"),
    ],
)  # fmt: skip
def test_real_number_bounds_and_messages(kwargs, bad, good, expected):
    assert checks.real_number("x", good, **kwargs) == good
    message = _message(ValueError, lambda: checks.real_number("x", bad, **kwargs))
    assert message == f"x must be {expected}; got {bad!r}"
    message = _message(TypeError, lambda: checks.real_number("x", "1", **kwargs))
    assert re.fullmatch(rf"x must be {re.escape(expected)}; got str '1'", message)


def test_floats_passes_float64_arrays_through_and_checks_the_rest():
    a = np.array([1.0, np.nan])
    assert checks.floats("a", a) is a  # no copy, and finiteness is the caller's
    np.testing.assert_array_equal(checks.floats("a", [1, 2]), [1.0, 2.0])
    assert checks.floats("a", np.arange(3)).dtype == np.float64
    with pytest.raises(TypeError, match="a must be an array of real numbers; got complex"):
        checks.floats("a", np.array([1j]))
    with pytest.raises(TypeError, match="a must be an array of real numbers; got boolean"):
        checks.floats("a", [True])
