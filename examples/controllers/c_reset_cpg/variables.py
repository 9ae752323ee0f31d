"""The variables of CResetCPG: `cosim fmu build --c examples/controllers/c_reset_cpg` generates its
modelDescription.xml and the framework's value-reference table (config.h) from MODEL, so the two
cannot disagree. Each variable names the field of the model struct (model.h) it lives in."""
import math

from controllers.variables import ModelDef, Variable

PHI0 = (math.pi / 2 + 0.1, 3 * math.pi / 2 + 0.1, 0.1, math.pi + 0.1)


def _variables():
    v = []
    P = lambda name, field, unit, start, what, var="tunable": v.append(  # noqa: E731
        Variable(name, "Real", "parameter", var, field, unit, what, start))
    P("T_sw", "T_sw", "s", 0.1, "swing duration (Eq. 3)")
    P("T_st", "T_st", "s", 0.3, "stance duration (Eq. 3)")
    P("D", "D", "m", 0.056, "AEP-PEP distance of the stance line")
    P("ramp_time", "ramp_time", "s", 3.0, "stride ramp: the AEP-PEP distance grows from 0 over it")
    P("K_lr", "K_lr", "1/s", 10.0, "left-right coupling K12 = K21 = K34 = K43 (Eqs. 6, 9)")
    P("swing_height", "swing_height", "m", 0.015, "apex of the swing arc above the stance line")
    P("hip_height", "hip_height", "m", 0.14, "depth of the stance line below the hip")
    for i in range(1, 5):
        P(f"phi0_{i}", f"phi0[{i - 1}]", "rad", PHI0[i - 1], f"initial phase of limb {i}", var="fixed")
    for i in range(1, 5):
        v.append(Variable(f"contact_{i}", "Boolean", "input", "discrete", f"contact[{i - 1}]", "1",
                          f"true while the tip of limb {i} touches the ground", False))
    for i in range(1, 5):
        v.append(Variable(f"phase_{i}", "Real", "output", "continuous", f"phase[{i - 1}]", "rad",
                          f"phase of limb {i} in [0, 2pi); 0 = PEP"))
    for i in range(1, 5):
        for j in (1, 2):
            v.append(Variable(f"theta_ref_{i}_{j}", "Real", "output", "continuous", f"theta_ref[{i - 1}][{j - 1}]",
                              "rad", f"target of joint {j} of limb {i} (Eq. 4)"))
    for i in range(1, 5):
        v.append(Variable(f"landings_{i}", "Integer", "output", "discrete", f"landings[{i - 1}]", "1",
                          f"phase resets (Eq. 7) of limb {i}"))
    return tuple(v)


MODEL = ModelDef("CResetCPG", "Phase-resetting CPG (Aoi et al. 2011, Eqs. 2, 6, 7, 9) in C on the quadruped-cosim "
                 "FMU framework", _variables(),
                 units=(("rad", {"rad": 1}), ("s", {"s": 1}), ("m", {"m": 1}), ("1/s", {"s": -1}), ("1", {})))
