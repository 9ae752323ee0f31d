"""Roll inertia of each half about the ground contact line (x axis at ground level under the body
axis), from the model's own link masses/inertias in the standing posture, and the reduced value
I_f I_r / (I_f + I_r): a physically motivated kappa0 for a roll mode in which the halves rock on
their feet (paper Eq. 8: f as the natural frequency of the body's roll mode in locomotion).

usage: python ground_inertia.py      -> data/ground_inertia.json (and printed)
"""
from __future__ import annotations

import json
import sys

import numpy as np

from body_exudyn import BodyUnit
from body_exudyn import kernels as K
from qlib import data

GEOMETRIES = {"default": {}, "waist_z+0.03": {"waist_z": 0.03}, "body_height0.1": {"body_height": 0.1},
              "hip_height0.12": {"hip_height0": 0.12, "stance_depth0": 0.12}}
HALVES = {"front": [5, 7, 8, 9, 10], "rear": [6, 11, 12, 13, 14]}


def ground_inertias(params: dict) -> dict:
    u = BodyUnit("b", kappa0_mode=0.0, **params)
    td = u.td
    q = u._q_standing()
    W = np.zeros(K.W_LEN)
    Rs, os_, ax = K.work_views(W)[:3]
    K.frames(q, td.I, td.G, Rs, os_, ax)
    res = {}
    for h, links in HALVES.items():
        inertia = mass = cz = 0.0
        for k in links:
            c = os_[k] + Rs[k] @ td.com[k]
            Iw = Rs[k] @ td.inertia[k] @ Rs[k].T
            # about the x axis through (y=0, z=0): I_xx(com) + m (y^2 + z^2)
            inertia += Iw[0, 0] + td.mass[k] * (c[1] ** 2 + c[2] ** 2)
            mass += td.mass[k]
            cz += td.mass[k] * c[2]
        res[h] = {"I_ground_line": inertia, "mass": mass, "com_height": cz / mass}
    i_f, i_r = res["front"]["I_ground_line"], res["rear"]["I_ground_line"]
    return {"kappa0_free_free": u.kappa0, "I_front_ground": i_f, "I_rear_ground": i_r,
            "I_reduced_ground": i_f * i_r / (i_f + i_r), "ratio_to_kappa0": i_f * i_r / (i_f + i_r) / u.kappa0,
            "half_com_height": res["front"]["com_height"]}


def main(argv: list[str]) -> int:
    out = {name: ground_inertias(p) for name, p in GEOMETRIES.items()}
    print(json.dumps(out, indent=1))
    data("ground_inertia.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
