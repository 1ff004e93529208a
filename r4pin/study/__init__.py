"""Studies at scale: a run as plain data (:class:`RunConfig`), grids and seeded draws over it
(:class:`Study`), run on Dask into a resumable Zarr store (``r4pin sweep``)."""

from .runconfig import CASES, BuiltRun, Case, ControllerConfig, FrictionConfig, Options, PlantConfig, RunConfig, build

__all__ = ["CASES", "Case", "RunConfig", "ControllerConfig", "PlantConfig", "FrictionConfig", "Options", "BuiltRun",
           "build"]
