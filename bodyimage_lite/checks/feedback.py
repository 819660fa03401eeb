"""How every check talks to the student: :class:`ExerciseFailed`, calling the student's function on
copies, comparing with a tolerance, and the message with its hint."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from bodyimage_lite.checks.exercises import EXERCISES


class ExerciseFailed(Exception):
    """An exercise's check failed; ``message`` says what failed and, when it can, why."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message

    def _render_traceback_(self) -> list[str]:
        """What IPython shows instead of a traceback: the message alone."""
        return self.message.splitlines()


# --- the two helpers every check uses: call the student's function, compare and explain -------------

# name -> (in words, test of a dtype)
_DTYPES = {
    "bool": ("a bool array", lambda dt: dt == np.bool_),
    "uint8": ("a uint8 array", lambda dt: dt == np.uint8),
    "float": ("an array of floats", lambda dt: dt.kind == "f"),
}


def _fmt(value) -> str:
    """A number in plain words: True/False, an integer, or a float with 4 significant digits."""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}" if abs(int(value)) >= 10_000 else str(int(value))
    value = float(value)
    return f"{value:,.0f}" if 1e4 <= abs(value) < 1e15 else f"{value:.4g}"


def _fmt_pair(expected, got) -> tuple[str, str]:
    """Both numbers as :func:`_fmt` writes them, with more digits where those would print the same:
    a message never reads "should be 715,542, got 715,542"."""
    a, b = _fmt(expected), _fmt(got)
    if isinstance(expected, (bool, np.bool_)) or isinstance(got, (bool, np.bool_)):
        return a, b
    x, y = float(expected), float(got)

    def shown(text: str) -> float:
        return float(text.replace(",", ""))

    if x == y or shown(a) != shown(b):  # they print differently already
        return a, b
    for digits in range(6, 18):
        more = f"{x:,.{digits}g}", f"{y:,.{digits}g}"
        if more[0] != more[1]:
            return more
    return a, b


def _kind(value) -> str:
    """'a float', 'an int', 'None': what came back, in words."""
    if value is None:
        return "None"
    name = type(value).__name__
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name}"


def _one_line(err: Exception) -> str:
    """The exception's first line of message, at most 200 characters, without a final full stop."""
    lines = str(err).strip().splitlines()
    text = lines[0].strip() if lines else ""
    text = text if len(text) <= 200 else text[:197] + "..."
    return f"{type(err).__name__}: {text}".rstrip(".: ") if text else type(err).__name__


@dataclass(frozen=True)
class Hint:
    """A hint in two steps. ``idea``: the concept and where to look (the equation, the axis, the
    case), never the code; shown the first time. ``closer``: added when the student makes the same
    mistake on the same exercise again in this session: it names the piece to change."""

    idea: str
    closer: str


_SEEN: dict[tuple[str, str], int] = {}  # (exercise, hint's idea) -> times shown in this session


def reset_hints() -> None:
    """Forget which hints were shown: the next mistake of each kind gets its first hint again."""
    _SEEN.clear()


def _hint(hint: str | Hint | None, number: str = "") -> str:
    """The hint's text for a failure message: a plain string as it is; a :class:`Hint`'s idea the
    first time, its idea and its closer from the second time on (for the same exercise)."""
    if not hint:
        return ""
    if isinstance(hint, str):
        return f" Hint: {hint}"
    key = (number, hint.idea)
    _SEEN[key] = _SEEN.get(key, 0) + 1
    if _SEEN[key] == 1:
        return f" Hint: {hint.idea}"
    return f" Hint: {hint.idea} Closer: {hint.closer}"


def _same(got: np.ndarray, expected: np.ndarray, rtol: float, atol: float) -> bool:
    """Equal shapes and values: exactly for bools and integers, within the tolerances for floats."""
    if got.shape != expected.shape:
        return False
    if got.dtype.kind in "biu" and expected.dtype.kind in "biu":
        return bool(np.array_equal(got, expected))
    return bool(np.allclose(got.astype(np.float64), expected.astype(np.float64), rtol, atol, equal_nan=True))


class _Exercise:
    """One exercise under check: its number, the student's function name, and how it fails."""

    def __init__(self, number: str, name: str | None = None):
        self.number = number
        self.name = name or EXERCISES[number][0]

    def fail(self, text: str):
        raise ExerciseFailed(f"Exercise {self.number} ({self.name}): {text}")

    def call(self, fn, args: tuple, case: str, error_hints=(), copy_args: bool = True):
        """Run the student's ``fn(*args)`` on copies of ``args``; any exception becomes a one-line failure.

        ``error_hints``: (substring of the exception's message, hint) pairs.
        """
        if not callable(fn):
            self.fail(f"pass the function itself, {self.name}, without calling it (got {_kind(fn)}).")
        try:
            with np.errstate(all="ignore"):
                return fn(*(copy.deepcopy(args) if copy_args else args))
        except NotImplementedError:
            raise ExerciseFailed(
                f"Exercise {self.number} ({self.name}) is not done yet: write its body in the cell above, "
                "then run this cell again."
            ) from None
        except Exception as err:  # any error of the student's code is reported in one line
            hint = next((h for key, h in error_hints if key in str(err)), None)
            raise ExerciseFailed(
                f"Exercise {self.number} ({self.name}): on {case} it raised {_one_line(err)}.{_hint(hint, self.number)}"
            ) from None

    def as_array(
        self, got, expected: np.ndarray, case: str, what: str, dtype=None, dtype_hint=None
    ) -> np.ndarray:
        """The student's result as an array of numbers, or a plain failure saying what came back."""
        if got is None:
            self.fail(f"on {case} it returned None. Hint: end the function with a `return` statement.")
        try:
            arr = np.asarray(got)
        except Exception:  # ragged lists, tensors that need .detach(), ...
            arr = np.asarray(None)
        if arr.dtype.kind not in "biuf":
            self.fail(f"on {case}, {what} should be numbers, but it returned {_kind(got)}.")
        if expected.ndim == 0:
            if arr.size != 1:
                self.fail(
                    f"on {case}, {what} should be one number, but it returned an array of shape {arr.shape}."
                )
            arr = arr.reshape(())
        if dtype is not None and not _DTYPES[dtype][1](arr.dtype):
            self.fail(
                f"on {case}, {what} should be {_DTYPES[dtype][0]}, but it has dtype {arr.dtype}."
                + _hint(dtype_hint, self.number)
            )
        return arr

    def compare(
        self,
        got,
        expected,
        case: str,
        what: str = "the result",
        *,
        mistakes=(),
        rtol: float = 1e-6,
        atol: float = 1e-9,
        dtype=None,
        dtype_hint=None,
        shape_hints=None,
        diagnose=None,
    ) -> None:
        """Fail unless ``got`` matches ``expected``; name the mistake when ``got`` matches one of them.

        ``mistakes``: (what a typical mistake returns, hint) pairs, tried in order (None entries skipped);
        ``shape_hints``: {wrong shape: hint}; ``diagnose(got) -> hint or None``: tried last.
        """
        expected = np.asarray(expected)
        arr = self.as_array(got, expected, case, what, dtype, dtype_hint)
        if arr.shape != expected.shape:
            hint = (shape_hints or {}).get(arr.shape)
            self.fail(
                f"on {case}, {what} should have shape {expected.shape}, but it has shape {arr.shape}."
                + _hint(hint, self.number)
            )
        if _same(arr, expected, rtol, atol):
            return
        hint = next(
            (h for alt, h in mistakes if alt is not None and _same(arr, np.asarray(alt), rtol, atol)), None
        )
        if hint is None and diagnose is not None:
            hint = diagnose(arr)
        if expected.ndim == 0:
            want, have = _fmt_pair(expected[()], arr[()])
            self.fail(f"on {case}, {what} should be {want}, got {have}.{_hint(hint, self.number)}")
        bad = ~np.isclose(arr.astype(np.float64), expected.astype(np.float64), rtol, atol, equal_nan=True)
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = str(index[0]) if len(index) == 1 else str(index)
        want, have = _fmt_pair(expected[index], arr[index])
        self.fail(
            f"on {case}, {what} at index {where} should be {want}, got {have}.{_hint(hint, self.number)}"
        )


def _correct(text: str) -> None:
    print(f"Correct: {text}")
