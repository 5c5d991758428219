"""The laboratory: gradings, packings, sample preparation (Section 2.4) and triaxial loading paths, on top
of the engine."""
