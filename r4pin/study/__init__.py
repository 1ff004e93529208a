"""Studies at scale: a run as plain data (:class:`RunConfig`), grids, variants and seeded draws over it
(:class:`Study`), run on Dask into a resumable Zarr store (:func:`run_study`, ``r4pin sweep``), read back
as an xarray Dataset (:func:`open_results`) and summarised (:func:`summarize`).

Dask, Zarr and xarray (the ``study`` extra) are imported only when a study runs or a store is read.
"""

from .build import BuiltRun, build
from .dimensions import Contrast, Draw, Grid, Variants
from .engine import SweepReport, run_study
from .record import METRICS, execute, simulate_config
from .runconfig import CASES, Case, ControllerConfig, FrictionConfig, Options, PlantConfig, RunConfig
from .spec import Study, StudyError, StudyRun, load_study, shipped_studies
from .store import StoreError, open_results
from .summary import StudySummary, summarize, write_summary

__all__ = ["CASES", "Case", "RunConfig", "ControllerConfig", "PlantConfig", "FrictionConfig", "Options", "BuiltRun",
           "build", "simulate_config", "execute", "METRICS", "Study", "StudyRun", "StudyError", "Grid", "Variants",
           "Draw", "Contrast", "load_study", "shipped_studies", "run_study", "SweepReport", "open_results",
           "StoreError", "summarize", "StudySummary", "write_summary"]
