"""Systems: units plus connections by variable name, and their validation before any step."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

from .errors import ValidationError  # noqa: F401  (raised here, re-exported)
from .unit import Causality, Unit, Variability, VarType

#: Explicit type conversions a connection may declare.
CONVERSIONS = {
    (VarType.BOOLEAN, VarType.REAL): "bool_to_real",   # false -> 0.0, true -> 1.0
    (VarType.REAL, VarType.BOOLEAN): "real_to_bool",   # value > 0.5 -> true
    (VarType.INTEGER, VarType.REAL): "int_to_real",
    (VarType.BOOLEAN, VarType.INTEGER): "bool_to_int",
    (VarType.INTEGER, VarType.BOOLEAN): "int_to_bool",  # nonzero -> true
}


@dataclass(frozen=True)
class Connection:
    """``src`` output -> ``dst`` input, each as 'unit.variable'."""

    src: str
    dst: str
    convert: str | None = None

    def to_dict(self) -> dict:
        return {"src": self.src, "dst": self.dst, "convert": self.convert}

    @classmethod
    def from_dict(cls, d) -> "Connection":
        return cls(d["src"], d["dst"], d.get("convert"))

    @property
    def src_unit(self) -> str:
        return self.src.split(".", 1)[0]

    @property
    def src_var(self) -> str:
        return self.src.split(".", 1)[1]

    @property
    def dst_unit(self) -> str:
        return self.dst.split(".", 1)[0]

    @property
    def dst_var(self) -> str:
        return self.dst.split(".", 1)[1]


@dataclass
class System:
    units: dict[str, Unit]
    connections: list[Connection]
    source: str = ""  # the study file, for error messages
    order: list[str] = field(default_factory=list)  # Gauss-Seidel order; default: insertion order

    def __post_init__(self):
        if not self.order:
            self.order = list(self.units)

    def problems(self, parameters: Mapping[str, Mapping[str, float]] = (),
                 tunable: Mapping[str, set[str]] = ()) -> list[str]:
        """Check connections and parameters; return readable problems (empty when valid).

        ``parameters`` maps unit -> {name: value}; ``tunable`` maps unit -> names that change during a run.
        """
        out: list[str] = []
        src = f" (in {self.source})" if self.source else ""
        sources_of: dict[str, list[str]] = {}
        for c in self.connections:
            ok = True
            for end, role in ((c.src, "source"), (c.dst, "destination")):
                if "." not in end:
                    out.append(f"connection {c.src} -> {c.dst}: {role} '{end}' must be 'unit.variable'{src}")
                    ok = False
            if not ok:
                continue
            vs = {}
            for unit, var, role in ((c.src_unit, c.src_var, "source"), (c.dst_unit, c.dst_var, "destination")):
                if unit not in self.units:
                    out.append(f"connection {c.src} -> {c.dst}: no unit named '{unit}' "
                               f"(units: {', '.join(self.units)}){src}")
                    ok = False
                    continue
                v = self.units[unit].variables.get(var)
                if v is None:
                    out.append(f"connection {c.src} -> {c.dst}: unit '{unit}' has no variable '{var}'{src}")
                    ok = False
                vs[role] = v
            if not ok:
                continue
            s, d = vs["source"], vs["destination"]
            if s.causality is not Causality.OUTPUT:
                out.append(f"connection {c.src} -> {c.dst}: unit '{c.src_unit}' variable '{c.src_var}' is a "
                           f"{s.causality.value}, but a connection must start at an output{src}")
            if d.causality is not Causality.INPUT:
                out.append(f"connection {c.src} -> {c.dst}: unit '{c.dst_unit}' variable '{c.dst_var}' is a "
                           f"{d.causality.value}, but a connection must end at an input{src}")
            if s.type is not d.type:
                need = CONVERSIONS.get((s.type, d.type))
                if need is None:
                    out.append(f"connection {c.src} -> {c.dst}: types {s.type.value} -> {d.type.value} "
                               f"cannot be converted{src}")
                elif c.convert != need:
                    out.append(f"connection {c.src} -> {c.dst}: {s.type.value} -> {d.type.value} needs an explicit "
                               f"convert = \"{need}\"{src}")
            elif c.convert is not None:
                out.append(f"connection {c.src} -> {c.dst}: convert = \"{c.convert}\" given, but both ends are "
                           f"{s.type.value}{src}")
            sources_of.setdefault(c.dst, []).append(c.src)
        for dst, srcs in sources_of.items():
            if len(srcs) > 1:
                out.append(f"input {dst} has {len(srcs)} sources ({', '.join(srcs)}); exactly one is allowed{src}")
        # Unconnected inputs keep their start values; that is allowed.
        for uname, params in dict(parameters).items():
            if uname not in self.units:
                out.append(f"parameters for unknown unit '{uname}' (units: {', '.join(self.units)}){src}")
                continue
            unit = self.units[uname]
            settable = sorted(n for n, v in unit.variables.items() if v.causality is Causality.PARAMETER)
            for name in params:
                v = unit.variables.get(name)
                if v is None:
                    out.append(f"unit '{uname}' has no parameter '{name}'{src}; its parameters are: "
                               f"{', '.join(settable)}")
                elif v.causality is not Causality.PARAMETER:
                    out.append(f"unit '{uname}' variable '{name}' is a {v.causality.value}, not a settable "
                               f"parameter{src}")
                elif name in dict(tunable).get(uname, set()) and v.variability is not Variability.TUNABLE:
                    out.append(f"unit '{uname}' parameter '{name}' is {v.variability.value}, so a study cannot "
                               f"change it during a run{src}")
        return out

    def validate(self, parameters: Mapping[str, Mapping[str, float]] = (),
                 tunable: Mapping[str, set[str]] = ()) -> None:
        p = self.problems(parameters, tunable)
        if p:
            raise ValidationError(p, self.source)
