"""Experiments: a configuration turned into a sample and a test, run into a result folder that can be
resumed (:mod:`~grainlab.experiments.driver`), the configuration schema and presets
(:mod:`~grainlab.experiments.config`), checkpoints and the plots of a run."""

from grainlab.experiments.driver import (DENSEST_SPHERES, LOCK, PREPARATION, RUN_FORMAT, RUN_VERSION, TOYOURA_SHAPES,
                                         check_inputs, environment, grading_file, grains_of, is_polyhedral, law_of, prepare, radii_of, read_run, resume,
                                         run_triaxial, save_prepared, shape_table, state_of)
from grainlab.experiments.exchange import export_packing, import_packing

__all__ = ["DENSEST_SPHERES", "LOCK", "PREPARATION", "RUN_FORMAT", "RUN_VERSION", "TOYOURA_SHAPES", "check_inputs",
           "environment", "export_packing", "grading_file", "grains_of", "import_packing", "is_polyhedral", "law_of",
           "prepare", "radii_of", "read_run", "resume", "run_triaxial", "save_prepared", "shape_table", "state_of"]
