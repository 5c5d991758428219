"""The engine: bodies, walls, contacts, the contact law, the broad and narrow phases, the interaction and
integration kernels, the compiled time loop, the :class:`~grainlab.engine.simulation.Simulation` that
composes them, and the measurements. It knows nothing of samples, tests or files."""
