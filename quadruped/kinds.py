"""Every study kind of the application, registered: importing this module fills
quadruped.study.registry.KINDS, in the order the kinds are listed (the order of error messages and
of the documentation). quadruped/__init__.py imports it, so that any use of the application knows
every kind while quadruped.study's loading imports none.

A new kind: one module (in quadruped/study/kinds/, or beside the code it builds on, as the
identification kinds are) whose import registers it, and its name here.
"""
from .study.kinds import single, grid, ramp, return_map, nested  # noqa: F401,I001  (registration order)
from .identify import kinds as identify_kinds  # noqa: F401  (sensitivity, calibrate)
