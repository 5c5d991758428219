"""grainlab: discrete element simulation of sand in laboratory tests.

Implements the DEM models of Toyoura sand of Mohamed, Duriez, Veylon & Peyras, Computers and
Geotechnics 142 (2021) 104551.
"""

import os
from importlib.metadata import PackageNotFoundError, version

import numba

# OpenMP launches a parallel region in a few µs where TBB takes hundreds when kernels alternate
# (measured in docs/performance.md); a user's NUMBA_THREADING_LAYER still wins.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]

try:
    __version__ = version("grainlab")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

from grainlab.engine.law import ContactLaw
from grainlab.engine.simulation import Simulation, SimulationError
from grainlab.engine.state import Particles, spheres
from grainlab.engine.walls import Walls, box, walls

__all__ = ["ContactLaw", "Simulation", "SimulationError", "Particles", "spheres", "Walls", "box", "walls",
           "__version__"]
