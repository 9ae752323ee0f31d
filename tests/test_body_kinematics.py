"""The tip/hip kinematics of the compiled contact kernel against Exudyn's own
SensorKinematicTree values, to 1e-12 (issue 3)."""
from __future__ import annotations

import numpy as np

from body_exudyn import BodyUnit

LIMBS = (1, 2, 3, 4)


def test_tip_kinematics_match_exudyn_sensors():
    # a posture with roll, pitch, yaw, waist and all joints non-zero, in the air and moving
    u = BodyUnit(exudyn_sensors=True, hip_height0=0.4, theta_w0=0.3, contact_on=0.0, gravity=0.0,
                 zeta0=0.0, sigma_leg=0.0)
    u.initialize(1e-4)
    s, buf = u.make_setter([f"theta_ref_{i}_{j}" for i in LIMBS for j in (1, 2)])
    buf[:] = np.linspace(-0.9, 1.2, 8)
    s()
    m = u.model
    checked = 0
    for k in range(1500):
        u.step()
        if k % 300 != 299:
            continue
        q, qt = u.coordinates()
        assert np.all(np.abs(q[3:6]) > 1e-3)       # orientation really non-trivial
        for i in LIMBS:
            tip = np.asarray(m.mbs.GetSensorValues(m.sensors[("tip_pos", i)]))
            vel = np.asarray(m.mbs.GetSensorValues(m.sensors[("tip_vel", i)]))
            hip = np.asarray(m.mbs.GetSensorValues(m.sensors[("hip_pos", i)]))
            mine = np.array([u.get(f"tip_{i}_{c}") for c in "xyz"])
            np.testing.assert_allclose(mine, tip, rtol=0, atol=1e-12)
            assert abs(u.get(f"hip_{i}_z") - hip[2]) < 1e-12
            # the tip velocity J(q) qt used by the contact damping
            from body_exudyn import kernels as K
            td = u.td
            W = np.zeros(K.W_LEN)
            pos = np.zeros((4, 3)); v = np.zeros((4, 3)); J = np.zeros((4, 3, 15))
            Rs, os_, axes = K.work_views(W)[:3]
            K.tip_kinematics(q, qt, td.I, td.G, Rs, os_, axes, pos, v, J)
            np.testing.assert_allclose(v[i - 1], vel, rtol=0, atol=1e-12)
            checked += 1
    assert checked == 20


def test_joint_convention_matches_contract():
    """Contract: tip rel. hip x = -l1 sin t1 - l2 sin(t1+t2), z = -l1 cos t1 - l2 cos(t1+t2)
    in a level body."""
    u = BodyUnit(contact_on=0.0, gravity=0.0, hip_height0=0.5, zeta0=0.0)
    t1, t2 = 0.4, 0.7
    u.set_parameters({f"theta0_{i}_{j}": (t1 if j == 1 else t2) for i in LIMBS for j in (1, 2)})
    u.initialize(1e-4)
    x0, y0, z0 = (u.get(f"x_{c}") for c in (1, 2, 3))
    l = 0.08
    dx = -l * np.sin(t1) - l * np.sin(t1 + t2)
    dz = -l * np.cos(t1) - l * np.cos(t1 + t2)
    hips = {1: (0.05, -0.05), 2: (0.05, 0.05), 3: (-0.15, -0.05), 4: (-0.15, 0.05)}
    for i in LIMBS:
        hx, hy = hips[i]
        assert abs(u.get(f"tip_{i}_x") - (x0 + hx + dx)) < 1e-15
        assert abs(u.get(f"tip_{i}_y") - (y0 + hy)) < 1e-15
        assert abs(u.get(f"tip_{i}_z") - (z0 + dz)) < 1e-15
