"""pamix — optimal mix of passive and active control in structures.

Given a structure (M, D, K) and a feedback controller u = G H x that gives the desired
closed loop, pamix redesigns the structure's springs, dampers and masses so that the closed
loop stays exactly the same while the active controller needs the least power
(Lu & Skelton, *Optimal mix of passive and active control in structures*).

The package, from the bottom up: ``errors`` and ``html`` (notebook views); ``models``
(lumped, opensees (the reader), fem, matrix, generators); ``analysis`` (control, robustness,
statespace); ``result``; ``plots``; ``redesign`` (the API); ``io`` (model files, result files); ``examples`` and ``example4`` (the paper);
``studies`` (sweeps, placement, scaling); ``cli``. Each imports only from below it.
"""

from __future__ import annotations

import sys as _sys

from . import _core, examples, interop, plots, results_io, studies
from .analysis import control, robustness
from .cli import sweep as cli_sweep  # noqa: F401
from .errors import (
    AccuracyWarning,
    ConvergenceError,
    DegenerateSolutionError,
    InfeasibleError,
    InputError,
    NoFeasibleChangeWarning,
    NumericalError,
    PamixError,
    SingularProblemError,
)
from .io import modelfile
from .lyapunov import LyapunovSolver, lyap, lyap_residual, schur
from .models import fem, generators
from .models.lumped import LumpedStructure
from .models.matrix import MatrixModel
from .redesign import redesign, redesign_defaults, redesign_terms
from .result import CheckReport, Plant, RedesignResult, Status, load_result, save_result
from .studies import scaling, sweeps
from .studies.sweeps import SweepTaskError, sweep

__version__: str = _core.__version__

# The modules' earlier paths (``import pamix.fem``, ``pamix.control.lqr``, ...) name the same
# module objects as their places in the layout.
for _name, _module in (
    ("fem", fem),
    ("generators", generators),
    ("control", control),
    ("robustness", robustness),
    ("modelfile", modelfile),
    ("scaling", scaling),
    ("sweeps", sweeps),
    ("cli_sweep", cli_sweep),
):
    _sys.modules.setdefault(f"{__name__}.{_name}", _module)
del _name, _module

__all__ = [
    "lyap",
    "lyap_residual",
    "LyapunovSolver",
    "schur",
    "LumpedStructure",
    "RedesignResult",
    "Status",
    "CheckReport",
    "Plant",
    "redesign",
    "redesign_terms",
    "redesign_defaults",
    "examples",
    "PamixError",
    "InputError",
    "SingularProblemError",
    "InfeasibleError",
    "ConvergenceError",
    "NumericalError",
    "DegenerateSolutionError",
    "AccuracyWarning",
    "NoFeasibleChangeWarning",
    "__version__",
    "modelfile",
    "interop",
    "results_io",
    "MatrixModel",
    "load_result",
    "save_result",
    "sweep",
    "SweepTaskError",
    "fem",
    "control",
    "generators",
    "plots",
    "robustness",
    "studies",
]
