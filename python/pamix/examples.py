"""The paper's numerical examples (Section V) and their reproduction.

``paper_example(n)`` returns the inputs of Example n (1, 2, 3) together with the numbers the
paper prints; :func:`reproduce` runs every example with every method and returns one row per
(example, method) with the paper's numbers beside pamix's.

Examples 1 and 2 share the fully connected three-mass system of the paper's Fig. 1:
m = (4, 2, 10), k = (2, 2, 4, 1, 3, 1), d = (0.42, 0.22, 1.04, 0.01, 0.03, 0.01),
Bk = Bd = [[1 0 0 1 −1 0], [0 1 0 −1 0 −1], [0 0 1 0 1 1]], Bm = I, B = [e2 e3], H = I,
and the covariance controller G printed in the paper. Example 3 uses the less connected
system of Fig. 2 with the LQ controller printed there; its printed data do not reproduce the
printed results: see :data:`EXAMPLE3_NOTE`.

>>> from pamix.examples import paper_example
>>> ex = paper_example(2)
>>> ex.structure.M.diagonal(), ex.lower[-3:]
(array([ 4.,  2., 10.]), array([ 4.,  2., 10.]))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputError
from .models.lumped import LumpedStructure
from .redesign import METHODS, redesign
from .result import RedesignResult

__all__ = ["PaperExample", "paper_example", "reproduce", "EXAMPLE3_NOTE", "METHODS"]


_BK12 = np.array(
    [
        [1.0, 0.0, 0.0, 1.0, -1.0, 0.0],
        [0.0, 1.0, 0.0, -1.0, 0.0, -1.0],
        [0.0, 0.0, 1.0, 0.0, 1.0, 1.0],
    ]
)
_G12 = np.array(
    [
        [0.0766, -0.1368, -0.1888, -0.0813, -1.0269, -0.1964],
        [0.0845, 0.0062, -0.1701, -0.0454, -0.0393, -1.2739],
    ]
)
_BK3 = np.array([[1.0, 1.0], [0.0, -1.0], [0.0, 1.0]])
_G3 = np.array(
    [
        [0.2432, -0.5968, -0.6344, -1.6659, -1.6264, -1.0877],
        [-0.0637, -0.1523, -0.6930, -0.2704, -0.2175, -2.8266],
    ]
)
_B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

EXAMPLE3_NOTE = (
    "Example 3 cannot be reproduced from its printed data: with Bk = Bd = [[1,1],[0,-1],[0,1]], "
    "k = (1, 1), d = (0.01, 0.01) and the printed LQ gain, U0 = trace(G H X Hᵀ Gᵀ) is 1.0576, not "
    "the printed 0.9245, so the data (connectivity, damper values or gain) differ from what the "
    "authors used (Fig. 2 is missing from the scan); and the printed Δd2 = -0.355 would make a "
    "damper of 0.01 negative, which the paper's own bound d >= 0 forbids. pamix computes the "
    "optimum of the printed data: the printed numbers are shown beside it, not matched."
)


@dataclass(frozen=True)
class PaperExample:
    """Inputs of one of the paper's examples and the numbers the paper prints.

    Attributes
    ----------
    number : int
    structure : LumpedStructure
    B, H, G : ndarray
        Actuators, sensors, the given controller.
    lower : ndarray
        Lower bounds on the element values after redesign, ordered (k, d, m).
    paper : dict
        The printed results: ``U0``, ``U``, ``reduction`` and ``dk``, ``dd``, ``dm``.
    reproducible : bool
        False for Example 3 (see :data:`EXAMPLE3_NOTE`).
    note : str
    """

    number: int
    structure: LumpedStructure
    B: np.ndarray
    H: np.ndarray
    G: np.ndarray
    lower: np.ndarray
    paper: dict[str, Any] = field(default_factory=dict)
    reproducible: bool = True
    note: str = ""

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`pamix.redesign` for this example."""
        return {"B": self.B, "H": self.H, "G": self.G, "lower": self.lower}

    def run(self, method: str = "exact", **options: Any) -> RedesignResult:
        """``pamix.redesign(self.structure, **self.kwargs(), method=method)``."""
        return redesign(self.structure, method=method, **self.kwargs(), **options)


def paper_example(n: int) -> PaperExample:
    """Inputs of the paper's Example ``n`` (1, 2 or 3) and its printed results.

    Parameters
    ----------
    n : int
        1: bounds k, d >= 0, m1, m2 >= 0, m3 >= 5. 2: k, d >= 0, masses may not decrease.
        3: the system of Fig. 2, bounds as in Example 1.

    Examples
    --------
    >>> import pamix
    >>> ex = pamix.examples.paper_example(1)
    >>> res = pamix.redesign(ex.structure, **ex.kwargs())
    >>> bool(abs(res.dk[0] - ex.paper["dk"][0]) < 2e-4)
    True
    """
    if n in (1, 2):
        st = LumpedStructure(
            Bk=_BK12,
            k=[2.0, 2.0, 4.0, 1.0, 3.0, 1.0],
            Bd=_BK12,
            d=[0.42, 0.22, 1.04, 0.01, 0.03, 0.01],
            Bm=np.eye(3),
            m=[4.0, 2.0, 10.0],
        )
        if n == 1:
            lower = np.concatenate([np.zeros(12), [0.0, 0.0, 5.0]])
            paper = {
                # Example 1 prints U0 = 0.2972; Example 2 prints 0.2792 for the same system
                # (a digit swap; 0.2792 is what the data give).
                "U0": 0.2792,
                "U0_printed": 0.2972,
                "U": 8.0273e-4,
                "reduction": 0.997,
                "dk": [-0.9701, -0.8903, -1.9518, -0.4850, -1.4551, -0.5213],
                "dd": [-0.2037, 0.4102, 0.1038, -0.0049, -0.0146, -0.0100],
                "dm": [-1.9401, -0.9848, -5.000],
            }
        else:
            lower = np.concatenate([np.zeros(12), [4.0, 2.0, 10.0]])
            paper = {
                "U0": 0.2792,
                "U": 0.0032,
                "reduction": 0.989,
                "dk": [0.0599, 0.2194, 0.0965, 0.0299, 0.0898, -0.0426],
                "dd": [0.0126, 1.0405, 1.2476, 0.0003, 0.0009, -0.0100],
                "dm": [0.1197, 0.0304, 0.0],
            }
        return PaperExample(n, st, _B.copy(), np.eye(6), _G12.copy(), lower, paper)
    if n == 3:
        st = LumpedStructure(
            Bk=_BK3, k=[1.0, 1.0], Bd=_BK3, d=[0.01, 0.01], Bm=np.eye(3), m=[4.0, 2.0, 10.0]
        )
        lower = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0])
        paper = {
            "U0": 0.9245,
            "U": 0.4123,
            "reduction": 0.554,
            "dk": [0.0, -0.4910],
            "dd": [0.0, -0.3550],
            "dm": [0.0, -0.9153, -5.0000],
        }
        return PaperExample(
            3, st, _B.copy(), np.eye(6), _G3.copy(), lower, paper, False, EXAMPLE3_NOTE
        )
    raise InputError(f"n: the paper's lumped examples are 1, 2 and 3, got {n!r}")


@dataclass
class ReproductionRow:
    """One (example, method) of :func:`reproduce`: the paper's numbers beside pamix's."""

    example: int
    method: str
    paper: dict[str, Any]
    result: RedesignResult
    check_ok: bool
    check_report: str
    max_delta_error: float

    @property
    def computed(self) -> dict[str, Any]:
        r = self.result
        return {
            "U0": r.U0,
            "U": r.U,
            "reduction": r.reduction,
            "dk": r.dk,
            "dd": r.dd,
            "dm": r.dm,
        }


def reproduce(
    examples: tuple[int, ...] = (1, 2, 3), methods: tuple[str, ...] = METHODS
) -> list[ReproductionRow]:
    """Run every example with every method; rows with the printed and computed numbers.

    ``max_delta_error`` is max |Δ_pamix − Δ_paper| over all printed element changes.
    """
    rows = []
    for n in examples:
        ex = paper_example(n)
        for method in methods:
            res = ex.run(method)
            rep = res.check(raise_on_failure=False)
            printed = np.concatenate([ex.paper["dk"], ex.paper["dd"], ex.paper["dm"]])
            err = float(np.max(np.abs(res.delta - printed)))
            rows.append(ReproductionRow(n, method, ex.paper, res, rep.ok, str(rep), err))
    return rows
