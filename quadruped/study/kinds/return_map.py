"""``kind = "return_map"``: Δ13 clamped at each target through the contract's clamp feature, then
released, at each value of the swept parameter; or free transients from initial Δ13 values. The
released Δ13 from landing to landing gives the return map and its fixed points (Fig. 7)."""
from __future__ import annotations

from cosim.config import ScheduleEvent

from ..errors import StudyError
from ..registry import register
from ..schema import NUM, whole_steps
from . import draft as D


class ReturnMapKind(D.NestableKind):
    name = "return_map"
    table = "return_map"
    schema = {"parameter": str, "values": list, "clamp_delta_13": list, "clamp_gain": NUM, "clamp_s": NUM,
              "release_s": NUM, "transient_initial_delta_13": list, "transient_s": NUM}

    def initial_deltas(self, data: dict) -> list:
        return [(f"return_map.transient_initial_delta_13[{i}]", v)
                for i, v in enumerate(data.get("return_map", {}).get("transient_initial_delta_13", []) or [])]

    def table_drafts(self, study, base: D.Draft, rm: dict, where: str) -> list[D.Draft]:
        p = study.path
        unit, name = D.split_name(study, f"{where}.parameter", rm.get("parameter"))
        values = D.number_list(p, f"{where}.values", rm.get("values"))
        D.check_swept_values(p, f"{where}.values", unit, name, values)
        h = float(study.data["study"].get("step_size_s", 1e-4))
        gain = float(rm.get("clamp_gain", 40.0))
        clamp_s, release_s = float(rm.get("clamp_s", 6.0)), float(rm.get("release_s", 4.0))
        for key, v in (("clamp_gain", gain), ("clamp_s", clamp_s), ("release_s", release_s)):
            if not v > 0:
                raise StudyError(p, f"{where}.{key}", f"must be > 0, got {v!r}")
        rel = whole_steps(p, f"{where}.clamp_s", clamp_s, h, 1)
        n_release = whole_steps(p, f"{where}.release_s", release_s, h, 1)
        targets = D.number_list(p, f"{where}.clamp_delta_13", rm.get("clamp_delta_13", []), allow_empty=True)
        transients = D.number_list(p, f"{where}.transient_initial_delta_13",
                                   rm.get("transient_initial_delta_13", []), allow_empty=True)
        if not targets and not transients:
            raise StudyError(p, where, "needs clamp_delta_13 and/or transient_initial_delta_13")
        transient_s = float(rm.get("transient_s", clamp_s + release_s))
        if not transient_s > 0:
            raise StudyError(p, f"{where}.transient_s", f"must be > 0, got {transient_s!r}")
        n_transient = whole_steps(p, f"{where}.transient_s", transient_s, h, 1)
        runs = []
        for v in values:
            for x in targets:
                d = D.with_initial(study, base, x)
                d.sweep = dict(base.sweep)
                D.set_fixed(study, d, unit, name, v)
                # Hold Δ13 (and Δ24) at x through the contract's clamp (Eq. 6 terms on limbs 1-3 and 2-4),
                # then release it.
                d.set("controller", {"clamp_gain": gain, "clamp_delta_13": x})
                d.schedule = [ScheduleEvent(rel, "controller", {"clamp_gain": 0.0}, {"clamped": 0.0})]
                d.info["clamp"] = {"target_delta_13": x, "release_step": rel, "gain": gain}
                d.meta.update(clamp_target_delta_13=x, release_t=rel * h)
                d.steps = rel + n_release
                runs.append(d)
            for x in transients:
                d = D.with_initial(study, base, x)
                d.sweep = dict(base.sweep)
                D.set_fixed(study, d, unit, name, v)
                d.info["clamp"] = {"target_delta_13": None, "release_step": 0, "gain": 0.0}
                d.meta.update(release_t=0.0)
                d.steps = n_transient
                runs.append(d)
        return runs


RETURN_MAP = register(ReturnMapKind())
