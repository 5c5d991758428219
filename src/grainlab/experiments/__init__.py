"""Experiments: a configuration turned into a sample and a test (:mod:`~grainlab.experiments.inputs`), run
into a result folder (:mod:`~grainlab.experiments.runfolder`) that can be resumed
(:mod:`~grainlab.experiments.driver`), the configuration schema and presets
(:mod:`~grainlab.experiments.config`), checkpoints and the plots of a run."""

from grainlab.experiments.driver import resume, run_triaxial
from grainlab.experiments.exchange import export_packing, import_packing
from grainlab.experiments.inputs import (DENSEST_SPHERES, TOYOURA_SHAPES, check_inputs, grading_file, grains_of,
                                         is_polyhedral, law_of, prepare, radii_of, save_prepared, shape_table,
                                         state_of)
from grainlab.experiments.runfolder import LOCK, PREPARATION, RUN_FORMAT, RUN_VERSION, environment, read_run

__all__ = ["DENSEST_SPHERES", "LOCK", "PREPARATION", "RUN_FORMAT", "RUN_VERSION", "TOYOURA_SHAPES", "check_inputs",
           "environment", "export_packing", "grading_file", "grains_of", "import_packing", "is_polyhedral", "law_of",
           "prepare", "radii_of", "read_run", "resume", "run_triaxial", "save_prepared", "shape_table", "state_of"]
