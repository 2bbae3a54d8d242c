"""One material type, shared by the DEM engine, the FEM reference and the cases.

A :class:`Material` carries every property any part of the workbench reads, in SI units, each optional: a
resistance case needs only ``rho_e``, a Joule case adds ``rho_c``, ``c`` and ``lam``, a torsion case ``G``
and ``tau_y``.  An engine asks for what it needs with :meth:`Material.require`, which names what is missing.

The transport and heat properties ``rho_e``, ``rho_c``, ``c`` and ``lam`` may depend on temperature: give a
:class:`Linear` law ``v(T) = v_ref (1 + alpha (T - T_ref))`` or a :class:`Table` of ``(T, value)`` points
(piecewise linear) in place of the number.  :meth:`Material.value` evaluates a property at temperatures,
:meth:`Material.at` freezes every law at one temperature (the constant-property material), and
:attr:`Material.temperature_dependent` says whether any law is present.  A table is refused outside its
range by default (``outside="refuse"``: a :class:`OutOfRange` error naming the property, the temperature and
the range); ``outside="clamp"`` holds the end values, ``outside="linear"`` extends the end segments.  A law
that would give a value <= 0 (a linear law below ``T_ref - 1 / alpha``) is refused the same way.  An engine
that models constant properties only reads a property with :meth:`Material.constant`, which refuses a law
by name instead of silently taking one value of it.

Several bodies of different materials (a copper bar pressed against a steel one) are a :class:`Bodies`:
a material per body, and a :class:`Contact` (a specific electrical contact resistance ``r_c`` [ohm m^2] and a
thermal contact conductance ``h_c`` [W/(m^2 K)]) on the interface of each pair of bodies that is an
imperfect joint; a pair not listed is perfectly joined.  An engine that knows which body each of its elements
(or cells) lies in turns it into a :class:`PerElement` material, which answers what a :class:`Material`
answers, one value per element.

The paper's two materials are defined here once: :data:`STEEL_304L` (table II) and :data:`CAST_IRON_40`
(table IV); :data:`COPPER` is the other metal of the contact cases.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np

from common.checks import number
from common.thermal import ROOM_TEMPERATURE_K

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


#: the properties that may be given as a temperature law
TEMPERATURE_PROPERTIES = ("rho_e", "rho_c", "c", "lam")
#: what a table does outside its temperature range
OUTSIDE = ("refuse", "clamp", "linear")


class OutOfRange(ValueError):
    """A temperature outside the range where a property's law is defined (or gives a positive value)."""


def _temperatures(T_K, what: str) -> np.ndarray:
    T = np.asarray(T_K, dtype=float)
    if not np.all(np.isfinite(T)):
        raise OutOfRange(f"{what}: temperature is not finite ({T.ravel()[~np.isfinite(T.ravel())][0]!r} K)")
    return T


@dataclass(frozen=True)
class Linear:
    """``v(T) = value (1 + alpha_per_K (T - T_ref_K))``, defined where it is > 0.

    value : the value at ``T_ref_K`` (in the property's unit).  alpha_per_K : the temperature coefficient
    [1/K] (304L's resistivity: about 8.3e-4, +40 % between 20 and 500 C).  T_ref_K : reference temperature [K].
    """

    value: float
    alpha_per_K: float
    T_ref_K: float = ROOM_TEMPERATURE_K

    def __post_init__(self):
        number(self.value, "Linear.value (the value at T_ref_K)", "the property's unit", lo=0.0, open_lo=True)
        number(self.alpha_per_K, "Linear.alpha_per_K", "1/K")
        number(self.T_ref_K, "Linear.T_ref_K (an absolute temperature)", "K", lo=0.0)
        for k in ("value", "alpha_per_K", "T_ref_K"):
            object.__setattr__(self, k, float(getattr(self, k)))

    @property
    def range_K(self) -> tuple[float, float]:
        """Where the law is > 0 [K]."""
        a = self.alpha_per_K
        if a > 0:
            return (max(0.0, self.T_ref_K - 1.0 / a), math.inf)
        if a < 0:
            return (0.0, self.T_ref_K - 1.0 / a)
        return (0.0, math.inf)

    def __call__(self, T_K, what: str = "the law") -> np.ndarray:
        T = _temperatures(T_K, what)
        v = self.value * (1.0 + self.alpha_per_K * (T - self.T_ref_K))
        if np.any(v <= 0):
            lo, hi = self.range_K
            bad = T.ravel()[np.ravel(v <= 0)][0]
            raise OutOfRange(f"{what}: the linear law gives a value <= 0 at {bad:.6g} K; it is valid in "
                             f"({lo:.6g}, {hi:.6g}) K")
        return v


@dataclass(frozen=True)
class Table:
    """Piecewise-linear ``v(T)`` through the points ``(T_K[k], values[k])``.

    T_K : strictly increasing temperatures [K] (>= 0), at least two.  values : the property there (> 0).
    outside : ``"refuse"`` (default: an :class:`OutOfRange` error naming the temperature and the range),
    ``"clamp"`` (the end values) or ``"linear"`` (the end segments extended; refused where that gives <= 0).
    """

    T_K: tuple
    values: tuple
    outside: str = "refuse"

    def __post_init__(self):
        T = tuple(number(t, "Table.T_K", "K") for t in np.ravel(self.T_K))
        v = tuple(number(x, "Table.values", "the property's unit") for x in np.ravel(self.values))
        if len(T) < 2 or len(T) != len(v):
            raise ValueError(f"Table: T_K and values must have the same length, >= 2; got {len(T)} and {len(v)}")
        if T[0] < 0 or any(b <= a for a, b in zip(T, T[1:], strict=False)):
            raise ValueError(f"Table.T_K must be absolute (>= 0 K) and strictly increasing, got {T}")
        if min(v) <= 0:
            raise ValueError(f"Table.values must all be > 0, got {v}")
        if self.outside not in OUTSIDE:
            raise ValueError(f"Table.outside must be one of {', '.join(OUTSIDE)}, got {self.outside!r}")
        object.__setattr__(self, "T_K", T)
        object.__setattr__(self, "values", v)

    def __call__(self, T_K, what: str = "the table") -> np.ndarray:
        T = _temperatures(T_K, what)
        t, v = np.asarray(self.T_K), np.asarray(self.values)
        lo, hi = t[0], t[-1]
        out = (T < lo) | (T > hi)
        if self.outside == "refuse" and np.any(out):
            bad = T.ravel()[np.ravel(out)][0]
            raise OutOfRange(f"{what}: {bad:.6g} K lies outside the table's range [{lo:.6g}, {hi:.6g}] K "
                             "(outside='refuse'; give outside='clamp' or 'linear' to extend it)")
        y = np.interp(T, t, v)
        if self.outside == "linear" and np.any(out):
            below, above = T < lo, T > hi
            y = np.where(below, v[0] + (T - lo) * (v[1] - v[0]) / (t[1] - t[0]), y)
            y = np.where(above, v[-1] + (T - hi) * (v[-1] - v[-2]) / (t[-1] - t[-2]), y)
            if np.any(y <= 0):
                bad = T.ravel()[np.ravel(y <= 0)][0]
                raise OutOfRange(f"{what}: the table extended linearly gives a value <= 0 at {bad:.6g} K")
        return y


LAWS = (Linear, Table)


@dataclass(frozen=True)
class Material:
    """An isotropic material, SI units; a property left ``None`` is unknown (and refused where needed).

    rho_e : electrical resistivity [ohm m].   rho_c : density [kg/m^3].
    c : specific heat capacity [J/(kg K)].     lam : thermal conductivity [W/(m K)].
    E : Young's modulus [Pa].  nu : Poisson's ratio [-], in (-1, 0.5).  G : shear modulus [Pa].
    tau_y : shear yield stress [Pa].
    Each given property is a finite number, > 0 (``nu`` in (-1, 0.5)); ``rho_e``, ``rho_c``, ``c`` and
    ``lam`` may instead be a :class:`Linear` law or a :class:`Table` (see the module docstring).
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
            if isinstance(v, LAWS):
                if f.name not in TEMPERATURE_PROPERTIES:
                    raise ValueError(f"material {self.name!r}: {f.name} ({meaning}) must be a number; only "
                                     f"{', '.join(TEMPERATURE_PROPERTIES)} may depend on temperature")
                continue
            lo, hi = (-1.0, 0.5) if f.name == "nu" else (0.0, None)
            v = number(v, f"material {self.name!r}: {f.name} ({meaning})", unit, lo=lo, hi=hi, open_lo=True,
                       open_hi=True)
            object.__setattr__(self, f.name, v)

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
    def laws(self) -> dict:
        """``{property: law}`` of the properties that depend on temperature."""
        return {n: getattr(self, n) for n in TEMPERATURE_PROPERTIES if isinstance(getattr(self, n), LAWS)}

    @property
    def temperature_dependent(self) -> bool:
        """Whether any property is a temperature law."""
        return bool(self.laws)

    def depends(self, *names: str) -> bool:
        """Whether any of the properties ``names`` is a temperature law."""
        return any(isinstance(getattr(self, n), LAWS) for n in names)

    def value(self, name: str, T_K):
        """Property ``name`` at the temperatures ``T_K`` [K] (scalar or array; a constant is broadcast)."""
        self.require(name, by=f"the value of {name}")
        v = getattr(self, name)
        if isinstance(v, LAWS):
            return v(T_K, f"material {self.name!r}: {name} ({PROPERTIES[name][0]})")
        T = _temperatures(T_K, f"material {self.name!r}: {name}")
        return np.full(T.shape, v) if T.shape else v

    def constant(self, name: str, by: str = "this computation") -> float:
        """Property ``name`` as a number; a ValueError when it is missing or a temperature law, which ``by``
        (a constant-property computation) does not model."""
        self.require(name, by=by)
        v = getattr(self, name)
        if isinstance(v, LAWS):
            raise ValueError(f"material {self.name!r}: {name} ({PROPERTIES[name][0]}) depends on temperature, "
                             f"which {by} does not model: use the coupled solve, or material.at(T_K) for the "
                             "properties frozen at one temperature")
        return v

    def at(self, T_K: float) -> Material:
        """The material with every law frozen at the temperature ``T_K`` [K] (itself when there is none)."""
        if not self.temperature_dependent:
            return self
        T = number(T_K, "T_K", "K")
        frozen = {n: float(self.value(n, T)) for n in self.laws}
        return dataclasses.replace(self, name=f"{self.name} at {T:g} K", **frozen)

    @property
    def diffusivity(self) -> float:
        """Thermal diffusivity ``lam / (rho_c c)`` [m^2/s] (constant properties)."""
        self.require("rho_c", "c", "lam", by="the diffusivity")
        by = "the diffusivity"
        return self.constant("lam", by) / (self.constant("rho_c", by) * self.constant("c", by))

    @property
    def volumetric_heat_capacity(self) -> float:
        """``rho_c c`` [J/(m^3 K)] (constant properties)."""
        self.require("rho_c", "c", by="the heat capacity")
        return self.constant("rho_c", "the heat capacity") * self.constant("c", "the heat capacity")


@dataclass(frozen=True)
class Contact:
    """An imperfect joint between two bodies: what the interface adds in series to the two bulks.

    r_c_ohm_m2 : specific electrical contact resistance [ohm m^2], finite and >= 0 (0: a perfect electrical
        joint; 1e-12 is a bonded interface, 1e-8 a clean bolted metal contact, 1e-3 a nearly open one).  The
        interface of area A adds ``r_c / A`` to the resistance and releases ``I^2 r_c / A`` of Joule heat.
    h_c_W_m2K : thermal contact conductance [W/(m^2 K)], > 0, ``inf`` for a perfect thermal joint (the
        default): the heat flux across the interface is ``h_c (T_1 - T_2)``.
    """

    r_c_ohm_m2: float = 0.0
    h_c_W_m2K: float = math.inf

    def __post_init__(self):
        r = number(self.r_c_ohm_m2, "Contact.r_c_ohm_m2 (specific contact resistance; 0: a perfect joint)",
                   "ohm m^2", lo=0.0)
        h = number(self.h_c_W_m2K, "Contact.h_c_W_m2K (thermal contact conductance; inf: a perfect thermal joint)",
                   "W/(m^2 K)", lo=0.0, hi=math.inf, open_lo=True)
        object.__setattr__(self, "r_c_ohm_m2", r)
        object.__setattr__(self, "h_c_W_m2K", h)

    @property
    def perfect(self) -> bool:
        """Whether the joint is perfect, electrically and thermally (``r_c = 0``, ``h_c = inf``)."""
        return self.r_c_ohm_m2 == 0 and math.isinf(self.h_c_W_m2K)


#: the joint between bodies that no contact names
PERFECT = Contact()


class Bodies:
    """Bodies of one solid, each of its own material, and the contacts between them.

    materials : ``{body name: Material}``, two or more bodies (the order is the bodies' index).
    contacts : ``{(body a, body b): Contact}`` on the interfaces that are imperfect joints; a pair not listed
        is perfectly joined (``r_c = 0``, ``h_c = inf``).
    """

    def __init__(self, materials: dict, contacts: dict | None = None):
        if not isinstance(materials, dict) or len(materials) < 1:
            raise ValueError("Bodies: materials must be a dict {body name: Material} with at least one body")
        for name, m in materials.items():
            if not isinstance(name, str) or not name:
                raise ValueError(f"Bodies: body names must be non-empty strings, got {name!r}")
            as_material(m, f"Bodies: body {name!r}")
        self.materials = dict(materials)
        self.contacts = {}
        if contacts is not None and not isinstance(contacts, dict):
            raise ValueError("Bodies: contacts must be a dict {(body a, body b): Contact}")
        for pair, c in (contacts or {}).items():
            if not (isinstance(pair, tuple) and len(pair) == 2 and all(isinstance(b, str) for b in pair)):
                raise ValueError(f"Bodies: a contact is keyed by a pair of body names (a, b), got {pair!r}")
            unknown = [b for b in pair if b not in self.materials]
            if unknown:
                raise ValueError(f"Bodies: contact {pair} names bodies {unknown} that have no material; bodies: "
                                 f"{', '.join(self.materials)}")
            if pair[0] == pair[1]:
                raise ValueError(f"Bodies: contact {pair} joins a body to itself")
            if not isinstance(c, Contact):
                raise ValueError(f"Bodies: contact {pair} must be a materials.Contact(r_c_ohm_m2, h_c_W_m2K), "
                                 f"got {type(c).__name__}")
            key = tuple(sorted(pair))
            if key in self.contacts:
                raise ValueError(f"Bodies: the contact between {key[0]!r} and {key[1]!r} is given twice")
            self.contacts[key] = c

    @property
    def names(self) -> tuple:
        return tuple(self.materials)

    def contact(self, a: str, b: str) -> Contact:
        """The joint between bodies ``a`` and ``b`` (:data:`PERFECT` where no contact names them)."""
        return self.contacts.get(tuple(sorted((a, b))), PERFECT)

    def per_element(self, index) -> PerElement:
        """The material of each element, ``index`` (n,) its body (an index into :attr:`names`)."""
        return PerElement(tuple(self.materials.values()), index, self.names)

    def require(self, *names: str, by: str = "this computation") -> Bodies:
        for m in self.materials.values():
            m.require(*names, by=by)
        return self

    @property
    def temperature_dependent(self) -> bool:
        return any(m.temperature_dependent for m in self.materials.values())

    def __repr__(self) -> str:
        return (f"Bodies({', '.join(f'{b}: {m.name}' for b, m in self.materials.items())}"
                + "".join(f"; {a}|{b}: {c}" for (a, b), c in self.contacts.items()) + ")")


class PerElement:
    """Materials indexed by element: what a :class:`Material` answers, one value per element.

    materials : the distinct materials; index : (n,) int, each element's material (an index into
    ``materials``); names : optional body names (messages).  :meth:`value` takes temperatures whose first axis
    is the element (``(n,)`` or ``(n, k)``: an element's quadrature points) or one temperature for all.
    """

    def __init__(self, materials, index, names=None):
        self.materials = tuple(as_material(m, "PerElement") for m in materials)
        idx = np.asarray(index)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer) or (len(idx) and (
                idx.min() < 0 or idx.max() >= len(self.materials))):
            raise ValueError(f"PerElement: index must be one integer in [0, {len(self.materials)}) per element")
        self.index = idx.astype(np.int64)
        self.names = tuple(names) if names is not None else tuple(m.name for m in self.materials)
        self.name = " | ".join(m.name for m in self.materials)

    @property
    def n(self) -> int:
        return len(self.index)

    def require(self, *names: str, by: str = "this computation") -> PerElement:
        for m in self.materials:
            m.require(*names, by=by)
        return self

    @property
    def laws(self) -> dict:
        out = {}
        for m in self.materials:
            for k, v in m.laws.items():
                out.setdefault(k, v)
        return out

    @property
    def temperature_dependent(self) -> bool:
        return any(m.temperature_dependent for m in self.materials)

    def depends(self, *names: str) -> bool:
        return any(m.depends(*names) for m in self.materials)

    def value(self, name: str, T_K) -> np.ndarray:
        """Property ``name`` of each element at the temperatures ``T_K`` [K] (first axis: the element; or one
        temperature for all)."""
        T = np.asarray(T_K, dtype=float)
        if T.ndim and T.shape[0] != self.n:
            raise ValueError(f"PerElement.value: temperatures must have {self.n} rows (one per element), got "
                             f"shape {T.shape}")
        out = np.empty(T.shape if T.ndim else (self.n,))
        for k, m in enumerate(self.materials):
            sel = self.index == k
            if sel.any():
                out[sel] = m.value(name, T[sel] if T.ndim else T)
        return out

    def constant(self, name: str, by: str = "this computation") -> np.ndarray:
        """(n,) property ``name`` of each element; refused where a material gives it a temperature law."""
        return np.array([m.constant(name, by) for m in self.materials], dtype=float)[self.index]

    def at(self, T_K: float) -> PerElement:
        return PerElement([m.at(T_K) for m in self.materials], self.index, self.names)

    @property
    def diffusivity(self) -> float:
        """The largest thermal diffusivity of the materials [m^2/s] (a stability bound needs the largest)."""
        return max(m.diffusivity for m in self.materials)

    def __repr__(self) -> str:
        return f"PerElement({self.name}; {self.n} elements)"


def as_material(value, by: str):
    """``value`` if it is a :class:`Material` (or a :class:`PerElement`: a material per element), else a
    ValueError that says what ``by`` expects."""
    if not isinstance(value, (Material, PerElement)):
        raise ValueError(f"{by}: material must be a materials.Material (e.g. materials.STEEL_304L or "
                         f"Material('name', rho_e=..., rho_c=..., c=..., lam=...)), got {type(value).__name__}")
    return value


#: AISI 304L stainless steel, the paper's table II
STEEL_304L = Material("AISI 304L", rho_e=0.73e-6, rho_c=7900.0, c=500.0, lam=15.0, E=210e9, nu=0.3)
#: ASTM 40 grey cast iron, the paper's table IV
CAST_IRON_40 = Material("ASTM 40 grey cast iron", rho_e=0.11e-6, rho_c=7060.0, G=48.062e9, tau_y=400e6)

#: 304L with the resistivity rising with temperature, +40 % between 20 and 500 C (the issue's figure):
#: ``rho_e(T) = 0.73e-6 (1 + 8.3e-4 (T - 293.15))`` ohm m; the rest as :data:`STEEL_304L`
STEEL_304L_RHO_T = dataclasses.replace(STEEL_304L, name="AISI 304L, rho_e(T)",
                                       rho_e=Linear(0.73e-6, 0.4 / 480.0, ROOM_TEMPERATURE_K))

#: annealed pure copper near 20 C (resistivity 1.72e-8 ohm m, IACS 100 %; 8960 kg/m^3, 385 J/(kg K),
#: 398 W/(m K))
COPPER = Material("copper", rho_e=1.72e-8, rho_c=8960.0, c=385.0, lam=398.0, E=117e9, nu=0.34)

#: the built-in materials by the name a scene file gives them
MATERIALS = {"STEEL_304L": STEEL_304L, "CAST_IRON_40": CAST_IRON_40, "STEEL_304L_RHO_T": STEEL_304L_RHO_T,
             "COPPER": COPPER}

__all__ = ["CAST_IRON_40", "COPPER", "LAWS", "MATERIALS", "OUTSIDE", "PERFECT", "TEMPERATURE_PROPERTIES", "Bodies",
           "Contact", "Linear", "Material", "OutOfRange", "PROPERTIES", "PerElement", "STEEL_304L",
           "STEEL_304L_RHO_T", "Table", "as_material"]
