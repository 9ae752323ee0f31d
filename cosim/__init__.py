"""Co-simulation of a body (Exudyn) and a controller (FMI 2.0 FMU) for the Aoi et al. (2011) quadruped."""
__version__ = "0.1.0"
