"""The quadruped application on the cosim core: the paper's system, study kinds, analysis, reports, CLI.

Aoi, Yamashita & Tsuchiya, Phys. Rev. E 83, 061909 (2011). See docs/architecture.md.

Importing the application registers its study kinds (quadruped/kinds.py), so that whatever part of
it is used first, every ``[study] kind`` is known.
"""
from . import kinds  # noqa: F401  (registers every study kind in quadruped.study.registry.KINDS)
