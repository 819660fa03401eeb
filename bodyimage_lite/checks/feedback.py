"""How every check talks to the student: :class:`ExerciseFailed`, calling the student's function on
copies of each case, reading what came back (:class:`Result`, :class:`Pair`, :class:`Maybe`), comparing
with tolerances that follow the result's dtype, and the message with a hint the answer has earned."""

from __future__ import annotations

import copy
import inspect
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from bodyimage_lite.checks.exercises import EXERCISES


class ExerciseFailed(Exception):
    """An exercise's check failed; ``message`` says what failed and, when it can, why."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message

    def _render_traceback_(self) -> list[str]:
        """What IPython shows instead of a traceback: the message alone."""
        return self.message.splitlines()


# --- numbers and values in words ---------------------------------------------------------------------

# name -> (in words, test of a dtype)
_DTYPES = {
    "bool": ("a bool array", lambda dt: dt == np.bool_),
    "uint8": ("a uint8 array", lambda dt: dt == np.uint8),
    "float": ("an array of floats", lambda dt: dt.kind == "f"),
}

_EPS64 = float(np.finfo(np.float64).eps)
_EPS32 = float(np.finfo(np.float32).eps)
# torch dtypes numpy has no equivalent of: read as float32, judged by their own precision
_TORCH_LOW = {torch.bfloat16: ("bfloat16", 2.0**-7)}


def _fmt(value) -> str:
    """A number in plain words: True/False, an integer, NaN, or a float with 4 significant digits."""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}" if abs(int(value)) >= 10_000 else str(int(value))
    value = float(value)
    if np.isnan(value):
        return "NaN"
    return f"{value:,.0f}" if 1e4 <= abs(value) < 1e15 else f"{value:.4g}"


def _fmt_pair(expected, got) -> tuple[str, str]:
    """Both numbers as :func:`_fmt` writes them, with more digits where those would print the same:
    a message never reads "should be 715,542, got 715,542"."""
    a, b = _fmt(expected), _fmt(got)
    if isinstance(expected, (bool, np.bool_)) or isinstance(got, (bool, np.bool_)) or "NaN" in (a, b):
        return a, b
    x, y = float(expected), float(got)

    def shown(text: str) -> float:
        return float(text.replace(",", ""))

    if x == y or not np.isfinite([x, y]).all() or shown(a) != shown(b):  # they print differently already
        return a, b
    for digits in range(6, 18):
        more = f"{x:,.{digits}g}", f"{y:,.{digits}g}"
        if more[0] != more[1]:
            return more
    return a, b


def _kind(value) -> str:
    """What came back, in words: 'None', 'a float (0.5)', 'a str ('abc')', 'an array of shape (2, 3)
    and dtype float64', 'a generator', 'a list of 3 items'."""
    if value is None:
        return "None"
    if isinstance(value, (bool, np.bool_, int, float, np.number)) and np.ndim(value) == 0:
        name = type(value).__name__
        return f"{'an' if name[0] in 'aeiou' else 'a'} {name} ({_fmt(value)})"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"a str ({shown!r})"
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    if isinstance(value, torch.Tensor):
        return (
            f"a torch tensor of shape {tuple(value.shape)} and dtype {str(value.dtype).replace('torch.', '')}"
        )
    if inspect.isgenerator(value):
        return "a generator (a function with yield; return the values instead)"
    if isinstance(value, (list, tuple)):
        return f"a {type(value).__name__} of {len(value)} item{'s' * (len(value) != 1)}"
    name = type(value).__name__
    return f"{'an' if name[0].lower() in 'aeiou' else 'a'} {name}"


def _one_line(err: Exception) -> str:
    """The exception's first line of message, at most 200 characters, without a final full stop."""
    lines = str(err).strip().splitlines()
    text = lines[0].strip() if lines else ""
    text = text if len(text) <= 200 else text[:197] + "..."
    return f"{type(err).__name__}: {text}".rstrip(".: ") if text else type(err).__name__


# --- hints ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Hint:
    """A hint in two steps. ``idea``: the concept and where to look (the equation, the axis, the
    case), in words, never code; shown the first time. ``closer``: added when the student makes the
    same mistake on the same exercise again in this session: it names the piece to change, not the line."""

    idea: str
    closer: str


_SEEN: dict[tuple[str, str], int] = {}  # (exercise, hint's idea) -> times shown in this session


def reset_hints() -> None:
    """Forget which hints were shown: the next mistake of each kind gets its first hint again."""
    _SEEN.clear()


def _hint(hint: Hint | None, number: str = "") -> str:
    """The hint's text for a failure message: its idea the first time, its idea and its closer from
    the second time on (for the same exercise)."""
    if hint is None:
        return ""
    key = (number, hint.idea)
    _SEEN[key] = _SEEN.get(key, 0) + 1
    if _SEEN[key] == 1:
        return f" Hint: {hint.idea}"
    return f" Hint: {hint.idea} Closer: {hint.closer}"


# --- what came back: read, compare, match ----------------------------------------------------------------


class Unreadable(Exception):
    """What came back is not what the check can compare (None, a string, a wrong shape, ...); ``text``
    says so in one sentence, starting after "on <case>, "."""

    def __init__(self, text: str):
        super().__init__(text)
        self.text = text


@dataclass(frozen=True)
class Raised:
    """A call that raised instead of returning: the exception's type and first line."""

    text: str


def _class(dtype) -> str:
    """bools, integers or floats: what a match between a mistake and an answer must share."""
    return "b" if dtype.kind == "b" else "i" if dtype.kind in "iu" else "f"


def _numeric(got) -> tuple[np.ndarray, str, float]:
    """``got`` as a numpy array, with its precision's name and machine epsilon (floats) or '' and 0.

    Torch tensors are detached and moved to the CPU; bfloat16 is read as float32 but keeps its own
    precision. Raises :class:`Unreadable` for anything that is not numbers."""
    name, eps = "", 0.0
    if isinstance(got, torch.Tensor):
        t = got.detach().cpu()
        if t.dtype in _TORCH_LOW:
            name, eps = _TORCH_LOW[t.dtype]
            t = t.float()
        got = t.numpy()
    if inspect.isgenerator(got) or isinstance(got, (str, bytes, dict, set)):
        raise Unreadable(f"it returned {_kind(got)}")
    try:
        with np.errstate(all="ignore"):
            arr = np.asarray(got)
    except Exception:  # ragged lists, objects numpy cannot hold
        raise Unreadable(f"it returned {_kind(got)}, which is not an array of numbers") from None
    if arr.dtype.kind not in "biuf":
        raise Unreadable(f"it returned {_kind(got)}, which is not numbers")
    if arr.dtype.kind == "f" and not name:
        name, eps = str(arr.dtype), float(np.finfo(arr.dtype).eps)
    return arr, name, eps


class Result:
    """What one returned value should be: a number or an array (its shape is the reference's), of a
    dtype ("bool", "uint8", "float" or any number), equal to the reference within tolerances.

    ``rtol``, ``atol``: the tolerances for a float64 result. ``cond``: how many units of the last place
    the computation may lose (its conditioning); a float32 result gets ``cond * eps32`` relative (and
    that times the reference's largest value absolute) where that is looser. A result of lower
    precision than float32 (float16, bfloat16) is judged as float32 and told so when that fails.
    """

    def __init__(
        self,
        what: str,
        dtype: str | None = None,
        rtol: float = 1e-6,
        atol: float = 1e-9,
        cond: float = 100.0,
    ):
        self.what, self.dtype, self.rtol, self.atol, self.cond = what, dtype, rtol, atol, cond

    def want(self, expected) -> str:
        """What should come back, in words: 'one number', 'a bool array of shape (2, 3)'."""
        exp = np.asarray(expected)
        if exp.ndim == 0:
            return "one number"
        words = _DTYPES[self.dtype][0] if self.dtype else "an array of numbers"
        return f"{words} of shape {exp.shape}"

    def tolerances(self, eps: float, expected: np.ndarray) -> tuple[float, float]:
        """(rtol, atol) for a result of machine epsilon ``eps`` (0 for integers and bools)."""
        eps = min(max(eps, _EPS64), _EPS32)  # below float32, the float32 tolerance and a word
        scale = float(np.max(np.abs(expected))) if expected.size and expected.dtype.kind in "biuf" else 0.0
        scale = scale if np.isfinite(scale) else 0.0
        return max(self.rtol, self.cond * eps), max(self.atol, self.cond * eps * scale)

    def read(self, got, expected) -> tuple[np.ndarray, str, float]:
        """The result as an array with the reference's number of dimensions, or :class:`Unreadable`."""
        exp = np.asarray(expected)
        if got is None:
            raise Unreadable(
                f"it returned None, but {self.what} should be {self.want(exp)}: a function ends with "
                "return and the value to give back"
            )
        try:
            arr, name, eps = _numeric(got)
        except Unreadable as odd:
            raise Unreadable(f"{odd.text}, but {self.what} should be {self.want(exp)}") from None
        if exp.ndim == 0:
            if arr.size != 1:
                raise Unreadable(f"{self.what} should be one number, but it returned {_kind(got)}")
            arr = arr.reshape(())
        elif arr.ndim == 0:
            raise Unreadable(f"{self.what} should be {self.want(exp)}, but it returned {_kind(got)}")
        elif arr.shape != exp.shape:
            raise Unreadable(f"{self.what} should have shape {exp.shape}, but it has shape {arr.shape}")
        if self.dtype is not None and not _DTYPES[self.dtype][1](arr.dtype):
            raise Unreadable(f"{self.what} should be {_DTYPES[self.dtype][0]}, but it has dtype {arr.dtype}")
        return arr, name, eps

    def close(self, arr: np.ndarray, exp: np.ndarray, eps: float) -> np.ndarray:
        """Elementwise: equal exactly (bools, integers) or within the tolerances for ``eps``."""
        if arr.dtype.kind in "biu" and exp.dtype.kind in "biu":
            return np.asarray(arr == exp)
        rtol, atol = self.tolerances(eps, exp)
        with np.errstate(all="ignore"):
            return np.isclose(arr.astype(np.float64), exp.astype(np.float64), rtol, atol, equal_nan=True)

    def differs(self, got, expected) -> str | None:
        """None when ``got`` is right; otherwise one sentence (after "on <case>, ") saying how it is not."""
        exp = np.asarray(expected)
        arr, name, eps = self.read(got, exp)
        ok = self.close(arr, exp, eps)
        if ok.all():
            return None
        low = ""
        if eps > _EPS32:  # float16, bfloat16: would its own precision have passed?
            rtol, atol = (
                max(self.rtol, self.cond * eps),
                max(self.atol, self.cond * eps * np.max(np.abs(exp))),
            )
            if np.allclose(arr.astype(np.float64), exp.astype(np.float64), rtol, atol, equal_nan=True):
                digits = round(-np.log10(eps))
                return (
                    f"your result is {name}; its {digits} or so significant digits cannot hold {self.what} "
                    "to the check's precision: compute it in float32 or float64"
                )
            low = f" (your result is {name})"
        if exp.ndim == 0:
            want, have = _fmt_pair(exp[()], arr[()])
            return f"{self.what} should be {want}, got {have}{low}"
        index = tuple(int(i) for i in np.argwhere(~ok)[0])
        where = str(index[0]) if len(index) == 1 else str(index)
        want, have = _fmt_pair(exp[index], arr[index])
        return f"{self.what} at index {where} should be {want}, got {have}{low}"

    def same(self, got, alt) -> bool:
        """Whether the student's ``got`` is what a mistake returned, ``alt``: the same shape, the same kind
        of numbers (bools, integers, floats) and values, within the tolerances of ``got``'s dtype."""
        a, _, eps_a = _numeric(got)
        b, _, _ = _numeric(alt)
        if a.shape != b.shape or _class(a.dtype) != _class(b.dtype):
            return False
        return bool(self.close(a, b, eps_a).all())


class Results:
    """Several results in order, each a :class:`Result` in ``parts``; :meth:`_split` reads a return
    value into them (raising :class:`Unreadable` for one that is not such a sequence)."""

    parts: tuple = ()

    def _split(self, got):
        return got

    def differs(self, got, expected) -> str | None:
        got = self._split(got)
        for part, g, e in zip(self.parts, got, expected, strict=True):
            text = part.differs(g, e)
            if text:
                return text
        return None

    def same(self, got, alt) -> bool:
        got, alt = self._split(got), self._split(alt)
        return all(p.same(g, a) for p, g, a in zip(self.parts, got, alt, strict=True))


class Pair(Results):
    """A pair of results, e.g. (index, motor row); ``what`` names it for the messages."""

    def __init__(self, what: str, first: Result, second: Result):
        self.what, self.parts = what, (first, second)

    def _split(self, got):
        if isinstance(got, (tuple, list)) and len(got) == 2:
            return got
        raise Unreadable(f"it returned {_kind(got)}, but it should return the pair {self.what}")


class Maybe:
    """A result or None (when the reference is None: e.g. a curve that never reaches its target)."""

    def __init__(self, result: Result, none_means: str):
        self.result, self.none_means = result, none_means

    def differs(self, got, expected) -> str | None:
        if expected is None:
            if got is None:
                return None
            return f"it returned {_kind(got)}, but {self.none_means}: the answer is None"
        if got is None:
            return f"it returned None, but {self.result.what} should be {_fmt(expected)}"
        return self.result.differs(got, expected)

    def same(self, got, alt) -> bool:
        if got is None or alt is None:
            return got is None and alt is None
        return self.result.same(got, alt)


def _reading(spec, value, expected):
    """What a value reads as for matching: the value, or the sentence :class:`Unreadable` says."""
    if isinstance(value, Raised):
        return value
    try:
        spec.differs(value, expected)  # raises Unreadable for what cannot be compared
    except Unreadable as odd:
        return odd
    except Exception as err:  # a value so odd that reading it fails: it matches nothing
        return Raised(f"unreadable {_one_line(err)}")
    return value


def _matches(spec, got, alt, expected) -> bool:
    """Whether the student's ``got`` and a mistake's ``alt`` are the same answer on one case: the same
    exception, the same unreadable value, or values equal within the tolerances."""
    a, b = _reading(spec, got, expected), _reading(spec, alt, expected)
    if isinstance(a, Raised) or isinstance(b, Raised):
        return isinstance(a, Raised) and isinstance(b, Raised) and a.text == b.text
    if isinstance(a, Unreadable) or isinstance(b, Unreadable):
        return isinstance(a, Unreadable) and isinstance(b, Unreadable) and a.text == b.text
    try:
        return spec.same(a, b)
    except Exception:  # the value cannot be read: it matches nothing
        return False


@dataclass(frozen=True)
class Case:
    """One input the check tries: ``text`` describes it for the messages, ``args`` are the function's."""

    text: str
    args: tuple


class _Exercise:
    """One exercise under check: its number, the student's function name, and how it fails."""

    def __init__(self, number: str, name: str | None = None):
        self.number = number
        self.name = name or EXERCISES[number][0]

    def fail(self, text: str):
        raise ExerciseFailed(f"Exercise {self.number} ({self.name}): {text}") from None

    def call(self, fn, args: tuple):
        """``fn(*args)`` on copies of ``args``: what it returned, or :class:`Raised` for an exception.

        A student's NotImplementedError ends the check at once: the exercise is not done yet."""
        if not callable(fn):
            self.fail(f"pass the function itself, {self.name}, without calling it (got {_kind(fn)}).")
        try:
            with np.errstate(all="ignore"):
                return fn(*copy.deepcopy(args))
        except NotImplementedError:
            raise ExerciseFailed(
                f"Exercise {self.number} ({self.name}) is not done yet: write its body in the cell above, "
                "then run this cell again."
            ) from None
        except Exception as err:  # any error of the student's code is reported in one line
            return Raised(_one_line(err))

    def _said(self, spec, got, expected) -> str | None:
        """None if ``got`` is right, else what is wrong in one sentence (after "on <case>")."""
        if isinstance(got, Raised):
            return f" it raised {got.text}"
        try:
            text = spec.differs(got, expected)
        except Unreadable as odd:
            text = odd.text
        except Exception as err:  # a value so odd that the check cannot read it: say so, no traceback
            text = f"the check cannot read what came back, {_kind(got)} ({_one_line(err)})"
        return None if text is None else f", {text}"

    def check(
        self,
        student,
        cases: Sequence[Case],
        reference: Callable,
        spec,
        mistakes: Sequence[tuple[Callable, Hint]] = (),
        adapt: Callable | None = None,
    ) -> list:
        """Run ``student`` on every case, compare with ``reference`` and fail on the first case that
        differs, with the hint of the first mistake that returns what the student's function returned on
        EVERY case (an exception counts as what came back: the same type and first line).

        ``spec``: a :class:`Result`, :class:`Pair` or :class:`Maybe`, or one per case (a list).
        ``mistakes``: (a function of the case's args returning what the mistake returns, hint).
        ``adapt(fn) -> fn``: wraps the student's function and each mistake alike (e.g. to take gradients).
        Returns what the student's function returned on each case.
        """
        specs = spec if isinstance(spec, list) else [spec] * len(cases)
        if not callable(student):
            self.call(student, ())  # says: pass the function itself
        run = adapt(student) if adapt else student
        got = [self.call(run, c.args) for c in cases]
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            expected = [reference(*copy.deepcopy(c.args)) for c in cases]
        for case, g, e, s in zip(cases, got, expected, specs, strict=True):
            said = self._said(s, g, e)
            if said is not None:
                hint = self._earned(got, expected, cases, specs, mistakes, adapt)
                self.fail(f"on {case.text}{said}.{_hint(hint, self.number)}")
        return got

    def _earned(self, got, expected, cases, specs, mistakes, adapt) -> Hint | None:
        """The hint of the first mistake whose outputs are the student's on every case, or None."""
        for fn, hint in mistakes:
            run = adapt(fn) if adapt else fn
            if all(
                _matches(s, g, self._mistake(run, c.args), e)
                for c, g, e, s in zip(cases, got, expected, specs, strict=True)
            ):
                return hint
        return None

    @staticmethod
    def _mistake(fn, args):
        """What a mistake returns on ``args`` (copies), or :class:`Raised`; its warnings (a mean of an
        empty slice, ...) are the kit's business, not the student's."""
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return fn(*copy.deepcopy(args))
        except Exception as err:
            return Raised(_one_line(err))


def _correct(text: str) -> None:
    print(f"Correct: {text}")
