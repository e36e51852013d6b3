"""The models pamix redesigns: lumped structures (:mod:`.lumped`), finite-element trusses and
frames (:mod:`.fem`; read from OpenSees by :mod:`.opensees`), structures given by matrices (:mod:`.matrix`), their builders
(:mod:`.generators`) and small test systems (:mod:`.small`). :mod:`.base` holds what they
share."""

from __future__ import annotations

from .base import first_order
from .fem import Frame2D, Truss
from .lumped import LumpedStructure
from .matrix import MatrixModel
from .small import chain_system, random_stable, second_order_state_space

__all__ = [
    "LumpedStructure",
    "Truss",
    "Frame2D",
    "MatrixModel",
    "first_order",
    "chain_system",
    "second_order_state_space",
    "random_stable",
]
