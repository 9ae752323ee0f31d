"""kappa0 (the free-free roll-mode inertia of body_exudyn) and the related inertias of the geometries
tried (BodyUnit.waist_info).

usage: python kappa0_table.py      -> data/kappa0_table.json (and printed)
"""
from __future__ import annotations

import json
import sys

from body_exudyn import BodyUnit
from qlib import data

GEOMETRIES = {"default": {}, "waist_z+0.03": {"waist_z": 0.03}, "waist_z-0.03": {"waist_z": -0.03},
              "hip_z+0.02": {"hip_z": 0.02}, "body_height0.1": {"body_height": 0.1},
              "knees_fwd": {"knee_dir_fore": 1, "knee_dir_hind": 1}}


def main(argv: list[str]) -> int:
    rows = {}
    for name, p in GEOMETRIES.items():
        wi = BodyUnit("b", kappa0_mode=0.0, **p).waist_info
        rows[name] = {k: round(v, 6) for k, v in wi.items()}
    print(json.dumps(rows, indent=1))
    data("kappa0_table.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
