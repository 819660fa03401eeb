"""How the kit writes a share for a reader: a percentage, or a mean ± std of percentages.

The house style puts a space before the sign ("89.3 %", "89.3 ± 16.3 %"), in the README, the docs,
the tables the kit writes, the explorer's readouts and the lessons' prints alike; every one of them
comes from here, so a table never mixes "0.79%" and "89.3 %" (``tests/test_architecture.py``).
"""

from __future__ import annotations

from collections.abc import Mapping


def percent(x, digits: int = 1) -> str:
    """A fraction as a percentage with ``digits`` decimals: 0.8934 -> "89.3 %", 0.12 (digits 0) -> "12 %".

    ``x`` is a share (1 is everything), not already in percent; rounded as Python's ``{x:.1%}`` rounds.
    """
    return f"{_hundred(x, 'x'):.{_digits(digits)}f} %"


def mean_std(mean, std=None, digits: int = 1, signed: bool = False, unit: str = " %") -> str:
    """A mean and its spread, both fractions, as percentages: 0.893, 0.163 -> "89.3 ± 16.3 %".

    ``mean`` may be a summary {"mean", "std"} (``metrics.summarise``) in place of the two numbers.
    ``signed``: a "+" on a positive mean (a difference: "+1.25 ± 0.40"); ``unit=""`` for percentage
    points, which a table's header names.
    """
    if isinstance(mean, Mapping):
        if std is not None:
            raise TypeError("mean_std takes a summary {'mean', 'std'} or two numbers, not both")
        mean, std = mean["mean"], mean["std"]
    if std is None:
        raise TypeError("mean_std needs the std as well as the mean (or a summary {'mean', 'std'})")
    d = _digits(digits)
    sign = "+" if signed else ""
    return f"{_hundred(mean, 'mean'):{sign}.{d}f} ± {_hundred(std, 'std'):.{d}f}{unit}"


def _hundred(x, name: str) -> float:
    try:
        return 100 * float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number (a fraction, 1 is everything); got {x!r}") from None


def _digits(digits) -> int:
    if isinstance(digits, bool) or not isinstance(digits, int) or digits < 0:
        raise ValueError(f"digits must be a whole number of decimals, 0 or more; got {digits!r}")
    return digits
