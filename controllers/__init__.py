"""Phase-resetting CPG (Aoi et al. 2011) as an FMI 2.0 Co-Simulation FMU built from C, plus its Python twin."""
