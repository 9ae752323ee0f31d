"""``kind = "ramp"``: the swept parameter raised and/or lowered over the run, as a staircase of dwell
levels (``step``, ``dwell_s``) or a continuous ramp (``rate_per_s``), after a settling time at the
start value; one run per direction and initial Δ13. How hysteresis is seen: the gait on the way up
against the way down (Figs. 5a, 6)."""
from __future__ import annotations

import math

from cosim.config import Ramp, ScheduleEvent

from ..errors import StudyError
from ..registry import register
from ..schema import NUM, whole_steps
from . import draft as D


class RampKind(D.NestableKind):
    name = "ramp"
    table = "ramp"
    schema = {"parameter": str, "up": list, "down": list, "mode": str, "step": NUM, "dwell_s": NUM,
              "rate_per_s": NUM, "settle_s": NUM, "initial_delta_13": list}

    def initial_deltas(self, data: dict) -> list:
        return [(f"ramp.initial_delta_13[{i}]", v)
                for i, v in enumerate(data.get("ramp", {}).get("initial_delta_13", []) or [])]

    def table_drafts(self, study, base: D.Draft, rp: dict, where: str) -> list[D.Draft]:
        p = study.path
        unit, name = D.split_name(study, f"{where}.parameter", rp.get("parameter"))
        mode = rp.get("mode", "staircase")
        if mode not in ("staircase", "continuous"):
            raise StudyError(p, f"{where}.mode", f"must be 'staircase' or 'continuous', got {mode!r}")
        h = float(study.data["study"].get("step_size_s", 1e-4))
        settle = float(rp.get("settle_s", 10.0))
        if settle < 0:
            raise StudyError(p, f"{where}.settle_s", f"must be >= 0, got {settle!r}")
        s0 = whole_steps(p, f"{where}.settle_s", settle, h)
        dirs = [(dn_, D.number_list(p, f"{where}.{dn_}", rp[dn_], 2)) for dn_ in ("up", "down") if dn_ in rp]
        if not dirs:
            raise StudyError(p, where, "needs 'up = [from, to]' and/or 'down = [from, to]'")
        if mode == "staircase":
            if "rate_per_s" in rp:
                raise StudyError(p, f"{where}.rate_per_s", "applies to mode = 'continuous' only")
            step = float(rp.get("step", 0.1))
            if not step > 0:
                raise StudyError(p, f"{where}.step", f"must be > 0 (the direction comes from 'up'/'down'), got {step!r}")
            dwell = float(rp.get("dwell_s", 5.0))
            if not dwell > 0:
                raise StudyError(p, f"{where}.dwell_s", f"must be > 0, got {dwell!r}")
            dn = whole_steps(p, f"{where}.dwell_s", dwell, h, 1)
        else:
            for key in ("step", "dwell_s"):
                if key in rp:
                    raise StudyError(p, f"{where}.{key}", "applies to mode = 'staircase' only")
            rate = float(rp.get("rate_per_s", 0.01))
            if not rate > 0:
                raise StudyError(p, f"{where}.rate_per_s", f"must be > 0 (the direction comes from 'up'/'down'), "
                                                           f"got {rate!r}")
        runs = []
        key = f"{unit}.{name}"
        for direction, (a, b) in dirs:
            if (b - a) * (1 if direction == "up" else -1) <= 0:
                raise StudyError(p, f"{where}.{direction}", f"[{a}, {b}] does not go {direction}")
            D.check_swept_values(p, f"{where}.{direction}", unit, name, [a, b])
            if mode == "staircase":
                if step > abs(b - a) + 1e-12:
                    raise StudyError(p, f"{where}.step", f"{step!r} is larger than the range {direction} [{a}, {b}] "
                                                         f"({abs(b - a):g}): only the first level would run")
                n_lv = int(math.floor(abs(b - a) / step + 1e-9)) + 1
                last = a + math.copysign(step * (n_lv - 1), b - a)
                if abs(last - b) > 1e-9 * max(1.0, abs(b)):
                    study.warnings.append(f"{where}.step = {step!r} does not divide the range [{a}, {b}]: the "
                                          f"staircase {direction} stops at {round(last, 12)!r}")
            for d13 in D.deltas_of(study, where.split(".")[0], "initial_delta_13"):
                d = D.with_initial(study, base, d13)
                d.meta.update(direction=direction, sweep_parameter=key)
                d.set(unit, D.assigned(study, d, unit, name, a))
                d.schedule = [ScheduleEvent(0, unit, D.assigned(study, d, unit, name, a), {key: a})]
                levels = [{"start_step": 0, "end_step": s0, "value": a, "settle": True}]
                if mode == "staircase":
                    for k in range(n_lv):
                        v = round(a + math.copysign(step * k, b - a), 12)
                        st = s0 + k * dn
                        d.schedule.append(ScheduleEvent(st, unit, D.assigned(study, d, unit, name, v), {key: v}))
                        levels.append({"start_step": st, "end_step": st + dn, "value": v, "settle": False})
                    d.steps = s0 + n_lv * dn
                else:
                    # the ramp's end is a whole number of steps; its values are exact at both ends
                    n_ramp = max(1, int(round(abs(b - a) / rate / h)))
                    if key == "controller.beta":
                        d.ramps = [Ramp(unit, D.VIRTUAL[key][0], s0, s0 + n_ramp, a, b, 100, key,
                                        via="quadruped.paper:stance_duration_values",
                                        via_args={"T_sw": D.swing_duration(study, d)})]
                    else:
                        d.ramps = [Ramp(unit, name, s0, s0 + n_ramp, a, b, 100, key)]
                    d.steps = s0 + n_ramp
                d.info["levels"] = levels
                runs.append(d)
        return runs


RAMP = register(RampKind())
