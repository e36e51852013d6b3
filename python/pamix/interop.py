"""Structures from any FE code and redesign results as python-control systems: the path of
:class:`~pamix.models.matrix.MatrixModel` (:mod:`pamix.models.matrix`),
:func:`~pamix.redesign.redesign_matrix` and :mod:`pamix.analysis.statespace`."""

from __future__ import annotations

from .analysis.statespace import closed_loop_matrices, statespace
from .models.matrix import MatrixModel
from .redesign import redesign_matrix

__all__ = ["MatrixModel", "redesign_matrix", "statespace", "closed_loop_matrices"]
