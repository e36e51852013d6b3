"""Studies built on the redesign: design sweeps (:mod:`.sweeps`), actuator placement and
robustness studies (:mod:`.placement`), the scaling study (:mod:`.scaling`)."""

from __future__ import annotations

from .placement import (
    PlacementRow,
    PlacementStudy,
    placement_problems,
    placement_study,
    robustness_cases,
    robustness_summary,
    truss_tower,
)

__all__ = [
    "PlacementRow",
    "PlacementStudy",
    "placement_problems",
    "placement_study",
    "robustness_cases",
    "robustness_summary",
    "truss_tower",
]
