"""cosim: a generic co-simulation core.

Units (cosim.unit: FMUs through fmpy, or Python units), systems of connected units and their
validation, a fixed-step master with observers, manipulators and stoppers, typed run
configurations, run identity, Parquet results, and execution of many runs in child processes
or on Dask. It knows nothing of any application; see docs/architecture.md.
"""
__version__ = "0.1.0"
