"""Engine specification and calibration, loaded from a data file.

The default file is the engine data file of the engine in force (:func:`dftwin.engines.active`;
``dftwin/data/engine_9l50df.toml`` for the default 9L50DF). Every number carries its source and
unit in that file; derived quantities (swept volume, turbine wheel diameter) are computed here
from it, never typed in.

A file is checked against the shipped default engine's file, which is the schema: an unknown
(misspelt) field and a missing field are one-line errors naming the file, the table and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import DftwinInputError
from ..tomlio import read_toml


class _Table(dict):
    """A table of the engine data file: a missing field is a one-line error naming file and table."""

    def __init__(self, data: dict, where: str, table: str) -> None:
        super().__init__({k: _Table(v, where, f"{table}.{k}" if table else k) if isinstance(v, dict) else v
                          for k, v in data.items()})
        self._where, self._table = where, table

    def __missing__(self, key):
        at = f"[{self._table}] " if self._table else ""
        raise DftwinInputError(f"{self._where}: {at}{key}: missing field; allowed: the fields of the shipped "
                               f"default engine data file (sections {', '.join(sorted(_schema()))})")


_SCHEMA: dict | None = None


def _schema() -> dict:
    """Key tree of the shipped default engine's data file (the schema of every engine data file)."""
    global _SCHEMA
    if _SCHEMA is None:
        from ..engines import DEFAULT, resolve

        _SCHEMA = read_toml(resolve(DEFAULT).spec, what="engine data file")
    return _SCHEMA


def _unknown_field(data: dict, schema: dict, table: str = "") -> tuple[str, str, list[str]] | None:
    """The first field of ``data`` the schema does not have: (table, field, allowed), or None."""
    for k, v in data.items():
        if k not in schema:
            return table, k, sorted(schema)
        if isinstance(v, dict) and isinstance(schema[k], dict):
            hit = _unknown_field(v, schema[k], f"{table}.{k}" if table else k)
            if hit:
                return hit
    return None


def _read(path: str | Path | None) -> tuple[dict[str, Any], str]:
    """The checked tables of ``path`` (None: the engine in force) and how messages name the file."""
    if path is None:
        from ..engines import active

        path = active().spec
        where = path.name  # a shipped file by its name, as the data files cite each other
    else:
        where = str(path)
    data = read_toml(path, what="engine data file")
    hit = _unknown_field(data, _schema())
    if hit:
        table, key, allowed = hit
        at = f"[{table}] " if table else ""
        raise DftwinInputError(f"{where}: {at}{key}: unknown field; allowed: {', '.join(allowed)}")
    return _Table(data, where, ""), where


@dataclass(frozen=True)
class EngineSpec:
    """The engine data file as nested mappings plus derived geometry.

    Attributes
    ----------
    data : dict
        The parsed TOML (sections ``engine``, ``air``, ``cylinder`` ...).
    source : str
        File it came from.
    """

    data: dict[str, Any]
    source: str = ""
    derived: dict[str, float] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path | None = None) -> "EngineSpec":
        """Load an engine data file (default: that of the engine in force, :func:`dftwin.engines.active`).

        Raises
        ------
        DftwinInputError
            The file is missing, not TOML, or has an unknown or a missing field (one line naming
            the file, table and field).
        """
        data, source = _read(path)
        spec = cls(data=data, source=source)
        spec._derive()
        return spec

    def __getitem__(self, section: str) -> dict[str, Any]:
        return self.data[section]

    def _derive(self) -> None:
        e = self.data["engine"]
        swept_cyl = math.pi / 4.0 * e["bore"] ** 2 * e["stroke"]  # m3
        d = self.derived
        d["swept_volume_cylinder"] = swept_cyl
        d["swept_volume"] = swept_cyl * e["cylinders"]  # m3, 1.0249 for the 9L50DF (0.683 for a 6L50DF)
        d["rated_omega"] = e["rated_speed"] * math.pi / 30.0  # rad/s
        d["rated_torque"] = e["rated_power"] * 1e3 / d["rated_omega"]  # N m
        d["cycles_per_rev"] = 2.0 / e["strokes_per_cycle"]  # working cycles per cylinder per revolution
        tc = self.data["turbocharger"]
        t = tc["turbine"]
        # Wheel diameter from the design blade-speed ratio at the design point:
        # U = BSR * C0 with C0 the isentropic spouting velocity of the design expansion.
        # Design expansion: estimated from the compressor design pressure ratio (turbine
        # expansion ratio ~ 0.92 x compressor ratio for a 4-stroke engine at MCR, estimate).
        cp_e = self.data["exhaust"]["cp"]
        gam_e = cp_e / (cp_e - self.data["exhaust"]["gas_constant"])
        er = 0.92 * tc["compressor"]["design_pressure_ratio"]
        c0 = math.sqrt(2.0 * cp_e * 780.0 * (1.0 - er ** (-(gam_e - 1.0) / gam_e)))
        u = t["design_blade_speed_ratio"] * c0
        d["turbine_wheel_diameter"] = u / (math.pi * tc["design_speed"] / 60.0)  # m
