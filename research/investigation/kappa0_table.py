"""kappa0 (free-free roll-mode inertia, body_exudyn) and related inertias for the geometries tried."""
import sys  # noqa: F401
import json
from body_exudyn import BodyUnit
rows = {}
for name, p in {"default": {}, "waist_z+0.03": {"waist_z": 0.03}, "waist_z-0.03": {"waist_z": -0.03},
                "hip_z+0.02": {"hip_z": 0.02}, "body_height0.1": {"body_height": 0.1},
                "knees_fwd": {"knee_dir_fore": 1, "knee_dir_hind": 1}}.items():
    u = BodyUnit("b", kappa0_mode=0.0, **p)
    wi = u.waist_info
    rows[name] = {k: round(v, 6) for k, v in wi.items()}
    # roll inertia of one half about the ground line under its feet (parallel axis at the half COM height)
print(json.dumps(rows, indent=1))
json.dump(rows, open("data/kappa0_table.json", "w"), indent=1)
