"""pamix — optimal mix of passive and active control in structures.

Given a structure (M, D, K) and a feedback controller u = G H x that gives the desired
closed loop, pamix redesigns the structure's springs, dampers and masses so that the closed
loop stays exactly the same while the active controller needs the least power
(Lu & Skelton, *Optimal mix of passive and active control in structures*).
"""

from __future__ import annotations

from . import (
    _core,
    examples,  # noqa: E402  (after redesign: examples uses it)
)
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
from .lyapunov import LyapunovSolver, lyap, lyap_residual, schur
from .redesign import (
    CheckReport,
    LumpedStructure,
    Plant,
    RedesignResult,
    redesign,
    redesign_defaults,
    redesign_terms,
)

__version__: str = _core.__version__

__all__ = [
    "lyap",
    "lyap_residual",
    "LyapunovSolver",
    "schur",
    "LumpedStructure",
    "RedesignResult",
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
]

# finite elements and controllers (helper "fem"): `pamix.fem.Truss`, `pamix.control.lqr`, ...
# ecosystem (issue 13): model files, results on disk, pictures, python-control
from . import control, fem, interop, modelfile  # noqa: E402, F401
from .interop import MatrixModel  # noqa: E402
from .results_io import load_result, save_result  # noqa: E402

__all__ += ["modelfile", "interop", "MatrixModel", "load_result", "save_result"]

# design sweeps and robustness (issue 14): `pamix.sweep(problems, executor=None)`
from .sweeps import SweepTaskError, sweep  # noqa: E402, F401

__all__ += ["sweep", "SweepTaskError"]

# every documented module is reachable after `import pamix` alone
from . import generators, plots, robustness, studies  # noqa: E402, F401

__all__ += ["generators", "plots", "robustness", "studies"]
