"""Files: the exchange formats of packings (grainlab's own, YADE, LIGGGHTS, VTK, polyhedra JSON), and the
atomic writers and readers of result files. Knows the engine's data, not the laboratory."""
