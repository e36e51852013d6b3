"""Exception classes of pamix.

Every error pamix raises on purpose is a :class:`PamixError`. Errors caused by the
caller's input also subclass :class:`ValueError`; numerical failures subclass
:class:`RuntimeError`, so ``except ValueError`` keeps working for code that does not
know pamix.
"""

from __future__ import annotations

__all__ = [
    "PamixError",
    "InputError",
    "SingularProblemError",
    "InfeasibleError",
    "ConvergenceError",
    "NumericalError",
    "DegenerateSolutionError",
    "AccuracyWarning",
    "NoFeasibleChangeWarning",
]


class PamixError(Exception):
    """Base class of all pamix errors."""


class InputError(PamixError, ValueError):
    """An argument has the wrong shape, is not finite, not symmetric, out of range, ..."""


class SingularProblemError(PamixError, ValueError):
    """The problem has no unique solution (e.g. Lyapunov with λi(A) + λj(A) = 0)."""


class InfeasibleError(PamixError, ValueError):
    """No admissible change satisfies the constraints (bounds and closed-loop match)."""


class ConvergenceError(PamixError, RuntimeError):
    """An iteration stopped before meeting its tolerance."""


class NumericalError(PamixError, RuntimeError):
    """A numerical failure that is not caused by the input (please report it)."""


class DegenerateSolutionError(PamixError, RuntimeError):
    """The optimum is physically meaningless (e.g. the redesigned mass matrix is singular)."""


class AccuracyWarning(UserWarning):
    """A numerical decision was close to its tolerance (e.g. the feasible subspace's rank
    gap is small): the result is returned, but check it. Filter or escalate it with
    :mod:`warnings` (``warnings.simplefilter("error", pamix.AccuracyWarning)``)."""


class NoFeasibleChangeWarning(UserWarning):
    """No design variable can change without changing the closed loop (Lemma 1): the
    redesign returns the original structure. The message says why, in the model's terms."""
