"""The thermal vocabulary both engines speak: room temperature, the time schemes, the stepping and coupling
specifications of a heat run, and the errors a heat run raises.

Time schemes.  Both engines march ``C dT/dt = -G T + q`` (DEM) or ``M dT/dt = -A T + q`` (FEM) by the theta
method: ``theta = 0`` explicit (forward Euler), ``1`` backward Euler (first order, L-stable), ``1/2``
Crank-Nicolson (second order).  :data:`SCHEMES` maps each name to its theta; the FEM takes the implicit ones
(:data:`IMPLICIT_SCHEMES`).  :data:`DEFAULT_SCHEME` is the default of every heat solve of both engines.

Errors.  :class:`StabilityError` (an explicit step above the stability bound, a temperature that became
non-finite), :class:`ThermalRunaway` (the temperature passed ``max_K`` or left a property law's range) and
:class:`CouplingError` (the fixed-point iteration of a coupled step did not converge).  All three are
ValueErrors (a step or a drive the problem does not admit); the last two are also RuntimeErrors (a run that
failed on the way), so that a handler of either kind catches them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: room temperature [K] (20 degrees Celsius): the default initial, fluid and reference temperature
ROOM_TEMPERATURE_K = 293.15

#: the time schemes, by name: theta
SCHEMES = {"explicit": 0.0, "backward-euler": 1.0, "crank-nicolson": 0.5}
#: the schemes that solve a linear system per step (theta > 0)
IMPLICIT_SCHEMES = ("backward-euler", "crank-nicolson")
#: the scheme a heat solve of either engine takes when none is named
DEFAULT_SCHEME = "crank-nicolson"

#: what a runaway does: raise :class:`ThermalRunaway`, or stop and return the result up to the last good state
ON_RUNAWAY = ("raise", "stop")


def scheme_theta(scheme, accepted=tuple(SCHEMES)) -> float:
    """theta of the scheme named ``scheme``; a ValueError naming the schemes ``accepted`` otherwise."""
    if not isinstance(scheme, str) or scheme not in accepted:
        raise ValueError(f"scheme must be one of {', '.join(accepted)}, got {scheme!r}")
    return SCHEMES[scheme]


class StabilityError(ValueError):
    """An explicit step above the stability bound, or a temperature that became non-finite."""


class ThermalRunaway(StabilityError, RuntimeError):
    """The temperature ran away: past ``max_K``, or out of a property law's range.

    ``t_s`` [s]: the time of the state that tripped it (``math.inf`` for a steady solve); ``T_K`` [K]: its
    hottest temperature; ``reason``: what happened.  With ``on_runaway="stop"`` a solve returns the result up to
    the last good state instead.
    """

    def __init__(self, t_s: float, T_K: float, reason: str):
        self.t_s, self.T_K, self.reason = float(t_s), float(T_K), reason
        when = "in the steady solve" if math.isinf(self.t_s) else f"at t = {t_s:.6g} s"
        super().__init__(f"thermal runaway {when}, T_max = {T_K:.6g} K: {reason}")


class CouplingError(StabilityError, RuntimeError):
    """The fixed-point iteration of a coupled step (or steady state) did not converge.

    ``t_s`` [s]: the time of the step (``math.inf`` for a steady solve); ``T_K`` [K]: the hottest temperature of
    the last iterate (NaN where unknown).
    """

    def __init__(self, message: str, t_s: float = math.nan, T_K: float = math.nan):
        super().__init__(message)
        self.t_s, self.T_K = float(t_s), float(T_K)


@dataclass(frozen=True)
class Stepping:
    """The time axis of a heat run.

    t_end_s : end time [s] (> 0), or None for the steady state.  dt_s : the step [s] (> 0; the step used is
    ``t_end_s / ceil(t_end_s / dt_s)``), None where the engine has a default (the DEM's explicit scheme takes
    ``dt_monotone``) or for the steady state.  scheme : a name of :data:`SCHEMES`.
    """

    t_end_s: float | None
    dt_s: float | None = None
    scheme: str = DEFAULT_SCHEME

    @property
    def steady(self) -> bool:
        """Whether this is the steady state (no end time)."""
        return self.t_end_s is None


#: the steady state
STEADY = Stepping(t_end_s=None)


@dataclass(frozen=True)
class Coupling:
    """The fixed point of a coupled (temperature-dependent) step and what a runaway does.

    coupling_rtol : the tolerance of the fixed point, relative; None: the engine's default.  What it
        measures is the engine's: the DEM accepts a step when no property law moved by more than
        ``coupling_rtol`` between the temperature the step was solved at and the one it reached (default
        1e-4); the FEM when the last Picard correction of the rise is below ``coupling_rtol`` times the
        change the step makes (default 1e-8), or, from a time step's third iterate on, the error the
        corrections' contraction leaves is below a tenth of that (:func:`fem_reference.coupled.contracted_within`).
    max_picard : fixed-point iterations before :class:`CouplingError`; None: the engine's default (DEM 30,
        FEM 50).
    max_K : the temperature [K] taken as a runaway (above the initial one).
    on_runaway : ``"raise"`` (:class:`ThermalRunaway`) or ``"stop"`` (the result up to the last good state,
        its ``runaway`` set).
    """

    coupling_rtol: float | None = None
    max_picard: int | None = None
    max_K: float = 3000.0
    on_runaway: str = "raise"

    def with_defaults(self, coupling_rtol: float, max_picard: int) -> Coupling:
        """This coupling with an engine's defaults in place of the fields left None."""
        return Coupling(coupling_rtol if self.coupling_rtol is None else self.coupling_rtol,
                        max_picard if self.max_picard is None else self.max_picard, self.max_K, self.on_runaway)


@dataclass(frozen=True)
class Boundary:
    """The thermal boundary of a heat run; the rest of the surface is adiabatic.

    fixed : ``{name: (where, T [K])}`` held faces or elements (where: the engine's, a physical surface name
        for the FEM; element indices, a mask or a face electrode for the DEM).
    convection : ``{name: (where, h [W/(m^2 K)], T_inf [K])}`` cooled faces, ``-lam dT/dn = h (T - T_inf)``.
    """

    fixed: dict | None = None
    convection: dict | None = None


@dataclass(frozen=True)
class Drive:
    """The electrodes: ``potentials`` ``{name: (where, potential [V])}`` held at a potential, ``currents``
    ``{name: (where, total current [A])}`` driven by a current (equipotential), as each engine's network or
    conduction solve takes them."""

    potentials: dict
    currents: dict | None = None
