"""The quadruped application on the cosim core: the paper's system, study kinds, analysis, reports, CLI.

Aoi, Yamashita & Tsuchiya, Phys. Rev. E 83, 061909 (2011). See docs/architecture.md.
"""
