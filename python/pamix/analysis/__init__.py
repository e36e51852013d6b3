"""Analysis of structures and closed loops: controller design (:mod:`.control`), robustness
before and after a redesign (:mod:`.robustness`), state-space systems of a result
(:mod:`.statespace`)."""
