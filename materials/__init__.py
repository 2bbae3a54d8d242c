"""One material type, shared by the DEM engine, the FEM reference and the cases.

A :class:`Material` carries every property any part of the workbench reads, in SI units, each optional: a
resistance case needs only ``rho_e``, a Joule case adds ``rho_c``, ``c`` and ``lam``, a torsion case ``G``
and ``tau_y``.  An engine asks for what it needs with :meth:`Material.require`, which names what is missing.
Every property is a number today; a temperature law (a line or a table of (T, value)) is meant to enter the
same field later, so that a user's material stays one object.

The paper's two materials are defined here once: :data:`STEEL_304L` (table II) and :data:`CAST_IRON_40`
(table IV).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

#: property -> (meaning, unit)
PROPERTIES = {
    "rho_e": ("electrical resistivity", "ohm m"),
    "rho_c": ("density", "kg/m^3"),
    "c": ("specific heat capacity", "J/(kg K)"),
    "lam": ("thermal conductivity", "W/(m K)"),
    "E": ("Young's modulus", "Pa"),
    "nu": ("Poisson's ratio", "-"),
    "G": ("shear modulus", "Pa"),
    "tau_y": ("shear yield stress", "Pa"),
}


@dataclass(frozen=True)
class Material:
    """An isotropic material, SI units; a property left ``None`` is unknown (and refused where needed).

    rho_e : electrical resistivity [ohm m].   rho_c : density [kg/m^3].
    c : specific heat capacity [J/(kg K)].     lam : thermal conductivity [W/(m K)].
    E : Young's modulus [Pa].  nu : Poisson's ratio [-], in (-1, 0.5).  G : shear modulus [Pa].
    tau_y : shear yield stress [Pa].
    Each given property is a finite number, > 0 (``nu`` in (-1, 0.5)).
    """

    name: str
    rho_e: float | None = None
    rho_c: float | None = None
    c: float | None = None
    lam: float | None = None
    E: float | None = None
    nu: float | None = None
    G: float | None = None
    tau_y: float | None = None

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ValueError(f"material name must be a string, got {self.name!r}")
        for f in fields(self):
            if f.name == "name":
                continue
            v = getattr(self, f.name)
            if v is None:
                continue
            meaning, unit = PROPERTIES[f.name]
            lo, hi = (-1.0, 0.5) if f.name == "nu" else (0.0, math.inf)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and lo < v < hi):
                valid = "in (-1, 0.5)" if f.name == "nu" else "finite and positive"
                raise ValueError(f"material {self.name!r}: {f.name} ({meaning} [{unit}]) must be {valid}, "
                                 f"got {v!r}")
            object.__setattr__(self, f.name, float(v))

    def require(self, *names: str, by: str = "this computation") -> Material:
        """``self``, once every property in ``names`` is known; otherwise a ValueError naming the missing ones."""
        unknown = [n for n in names if n not in PROPERTIES]
        if unknown:
            raise ValueError(f"unknown material properties {unknown}; valid: {', '.join(PROPERTIES)}")
        missing = [n for n in names if getattr(self, n) is None]
        if missing:
            what = ", ".join(f"{n} ({PROPERTIES[n][0]} [{PROPERTIES[n][1]}])" for n in missing)
            raise ValueError(f"material {self.name!r} lacks {what}, which {by} needs")
        return self

    @property
    def diffusivity(self) -> float:
        """Thermal diffusivity ``lam / (rho_c c)`` [m^2/s]."""
        self.require("rho_c", "c", "lam", by="the diffusivity")
        return self.lam / (self.rho_c * self.c)

    @property
    def volumetric_heat_capacity(self) -> float:
        """``rho_c c`` [J/(m^3 K)]."""
        self.require("rho_c", "c", by="the heat capacity")
        return self.rho_c * self.c


def as_material(value, by: str) -> Material:
    """``value`` if it is a :class:`Material`, else a ValueError that says what ``by`` expects."""
    if not isinstance(value, Material):
        raise ValueError(f"{by}: material must be a materials.Material (e.g. materials.STEEL_304L or "
                         f"Material('name', rho_e=..., rho_c=..., c=..., lam=...)), got {type(value).__name__}")
    return value


#: AISI 304L stainless steel, the paper's table II
STEEL_304L = Material("AISI 304L", rho_e=0.73e-6, rho_c=7900.0, c=500.0, lam=15.0, E=210e9, nu=0.3)
#: ASTM 40 grey cast iron, the paper's table IV
CAST_IRON_40 = Material("ASTM 40 grey cast iron", rho_e=0.11e-6, rho_c=7060.0, G=48.062e9, tau_y=400e6)

#: the built-in materials by the name a scene file gives them
MATERIALS = {"STEEL_304L": STEEL_304L, "CAST_IRON_40": CAST_IRON_40}

__all__ = ["CAST_IRON_40", "MATERIALS", "Material", "PROPERTIES", "STEEL_304L", "as_material"]
