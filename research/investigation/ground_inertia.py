"""Roll inertia of each half about the ground contact line (x axis at ground level under the body
axis), from the model's own link masses/inertias in the standing posture, and the reduced value
I_f I_r / (I_f + I_r): a physically motivated kappa0 for a roll mode in which the halves rock on
their feet (paper Eq. 8: f as the natural frequency of the body's roll mode in locomotion)."""
import sys  # noqa: F401
import json
import numpy as np
from body_exudyn import BodyUnit
from body_exudyn import kernels as K
from body_exudyn.model import NQ

out = {}
for name, p in {"default": {}, "waist_z+0.03": {"waist_z": 0.03}, "body_height0.1": {"body_height": 0.1},
                "hip_height0.12": {"hip_height0": 0.12, "stance_depth0": 0.12}}.items():
    u = BodyUnit("b", kappa0_mode=0.0, **p)
    td = u.td
    q = u._q_standing()
    W = np.zeros(K.W_LEN)
    Rs, os_, ax = K.work_views(W)[:3]
    K.frames(q, td.I, td.G, Rs, os_, ax)
    halves = {"front": [5, 7, 8, 9, 10], "rear": [6, 11, 12, 13, 14]}
    res = {}
    for h, links in halves.items():
        I = 0.0; m = 0.0; cz = 0.0
        for k in links:
            c = os_[k] + Rs[k] @ td.com[k]
            Iw = Rs[k] @ td.inertia[k] @ Rs[k].T
            # about the x axis through (y=0, z=0): I_xx(com) + m (y^2 + z^2)
            I += Iw[0, 0] + td.mass[k] * (c[1] ** 2 + c[2] ** 2)
            m += td.mass[k]; cz += td.mass[k] * c[2]
        res[h] = {"I_ground_line": I, "mass": m, "com_height": cz / m}
    If, Ir = res["front"]["I_ground_line"], res["rear"]["I_ground_line"]
    out[name] = {"kappa0_free_free": u.kappa0, "I_front_ground": If, "I_rear_ground": Ir,
                 "I_reduced_ground": If * Ir / (If + Ir), "ratio_to_kappa0": If * Ir / (If + Ir) / u.kappa0,
                 "half_com_height": res["front"]["com_height"]}
print(json.dumps(out, indent=1))
json.dump(out, open("data/ground_inertia.json", "w"), indent=1)
