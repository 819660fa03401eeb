"""Automatic feedback for the lesson notebooks' exercises.

A notebook cell defines the student's function and hands it to the check of its exercise::

    from bodyimage_lite import checks

    def composite(render, mask, background):
        ...  # the student's code

    checks.composite(composite)

Conventions
-----------
- One check per exercise, named after the function the student writes. :data:`EXERCISES` maps
  each exercise number to that name and a one-line description; :data:`SIGNATURES` holds a stub
  of each function (signature, docstring, ``raise NotImplementedError``) for the notebooks.
  Exercise 3.2 has two functions and one check: ``checks.schedules(lr_schedule, alpha_schedule)``.
- A check runs the student's function on all its cases, small ones whose answers can be worked out
  by hand (the simplest first, then the boundaries its docstring states) and random ones, each against
  the kit's own code (the reference). The random cases are seeded: a check gives the same verdict
  every time. ``tests/test_check_mutants.py`` shows that the cases catch every mutant of the
  reference solution that computes something else (docs/checks.md).
- On success it prints one line starting with "Correct:" and returns None.
- On failure it raises :class:`ExerciseFailed`. Its message starts with "Exercise <number>
  (<function>)" and says in one or two sentences which input failed first, what was expected and what
  came back (for arrays: the first differing index and both values, 4 significant digits).
- Whatever comes back gets one line, never a traceback: None, a string, NaN, a generator, a wrong
  shape or dtype, a ragged list; torch tensors are read as arrays (detached, on the CPU).
- Floats are compared with tolerances that suit the computation: ``rtol``/``atol`` for float64, and
  for float32 ``cond * eps32`` where looser (``cond``: how many units in the last place the computation
  may lose). A result below float32 (float16, bfloat16) is judged as float32; where that fails but its
  own precision would pass, the message says so ("your result is float16; ..."). Bools and uint8
  images are compared exactly.
- A hint is earned: it is shown only when the student's function returned what a typical mistake
  returns on EVERY case the check ran (the same values, or the same exception and first line).
  A :class:`Hint`'s idea names the concept and where to look, in words (no code); when the student
  makes the same mistake on the same exercise again, its "Closer:" part names the piece to change,
  not the line (:func:`reset_hints` forgets what was shown).
- A function that still raises NotImplementedError is "not done yet"; any other exception is
  reported in one line (its type and the first line of its message).
- The student's function gets copies of the inputs: changing them in place does no harm.

Layout: :mod:`.exercises` (the table and the stubs), :mod:`.feedback` (how a check calls, reads, compares
and explains), one module a lesson (:mod:`.lesson01` ... :mod:`.lesson08`).
"""

from bodyimage_lite.checks.exercises import EXERCISES, SIGNATURES
from bodyimage_lite.checks.feedback import ExerciseFailed, Hint, reset_hints
from bodyimage_lite.checks.lesson01 import body_from_variance, knn_variance, samples_needed
from bodyimage_lite.checks.lesson02 import area_downsample, composite, ground_truth_mask
from bodyimage_lite.checks.lesson03 import paper_losses, schedules
from bodyimage_lite.checks.lesson04 import equal_posterior_threshold, gmm_threshold
from bodyimage_lite.checks.lesson05 import appearance_match, mask_match
from bodyimage_lite.checks.lesson06 import sweep_postures, worst_posture
from bodyimage_lite.checks.lesson07 import object_share, touching_samples
from bodyimage_lite.checks.lesson08 import knn_body_mask, samples_to_reach

__all__ = [
    "EXERCISES",
    "SIGNATURES",
    "ExerciseFailed",
    "Hint",
    "appearance_match",
    "area_downsample",
    "body_from_variance",
    "composite",
    "equal_posterior_threshold",
    "gmm_threshold",
    "ground_truth_mask",
    "knn_body_mask",
    "knn_variance",
    "mask_match",
    "object_share",
    "paper_losses",
    "reset_hints",
    "samples_needed",
    "samples_to_reach",
    "schedules",
    "sweep_postures",
    "touching_samples",
    "worst_posture",
]
