"""Cohesive Euler-Bernoulli beams between bonded element centres (Andre et al. 2012, paper ref. [15]).

Every bond ``(i, j)`` is a straight 3D beam from centre ``x_i`` to centre ``x_j``: length ``L = |x_j - x_i|``,
circular section of radius ``r_mu = ratio (r_i + r_j) / 2``, Young's modulus ``E_mu`` and shear modulus
``G_mu = E_mu / (2 (1 + nu_mu))``.  Section: ``A = pi r_mu^2``, ``I = pi r_mu^4 / 4`` (both bending axes),
``J = pi r_mu^4 / 2`` (torsion).  Each element carries 6 degrees of freedom, ``(u_x, u_y, u_z, theta_x,
theta_y, theta_z)``, global DOF ``6 i + k``.

Local frame: ``e1`` along the beam, ``e2``, ``e3`` any orthonormal completion (the section is circular, so the
choice does not matter).  In that frame the beam is the standard 12 x 12 frame element (Przemieniecki 1968):
axial ``EA / L``, torsion ``G J / L``, and for each bending plane ``12 EI / L^3``, ``6 EI / L^2``, ``4 EI / L``,
``2 EI / L``; linear kinematics (small displacements and rotations).  Rigid motions ``u = a + w x X``,
``theta = w`` strain no beam.

Stress at the outer fibre of a beam, from its end forces (tension ``N``, torque ``T``, bending moments
``M = |(M_2, M_3)|`` at each end, largest of the two ends: the moment is linear along an Euler-Bernoulli beam):

- ``normal``: ``sigma = N / A + r_mu M / I`` (axial + bending, the largest tensile normal stress);
- ``principal``: ``sigma_1 = sigma / 2 + sqrt(sigma^2 / 4 + tau^2)`` with ``tau = |T| r_mu / J``, the largest
  principal stress where the normal stress is largest (Rankine: a brittle material such as grey cast iron
  fails in tension on the 45 degree helix of torsion, where ``sigma_1 = tau``).  Transverse shear is left
  out: in Euler-Bernoulli theory it vanishes at the outer fibre where the normal stress peaks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from common.checks import number

STRESS_MEASURES = ("principal", "normal")
DOF = 6  #: degrees of freedom per element: 3 translations [m], 3 rotations [rad]


@dataclass(frozen=True)
class BeamParameters:
    """Micro parameters of the cohesive beams.

    E_mu : beam Young's modulus [Pa], finite and > 0.
    radius_ratio : beam radius over the mean radius of the two elements it joins, in (0, 2].
    nu_mu : micro Poisson ratio giving ``G_mu = E_mu / (2 (1 + nu_mu))``, in (-1, 0.5); 0.3 as Andre et al.
    """

    E_mu: float
    radius_ratio: float = 0.5
    nu_mu: float = 0.3

    def __post_init__(self):
        number(self.E_mu, "E_mu (beam Young's modulus)", "Pa", lo=0.0, open_lo=True)
        number(self.radius_ratio, "radius_ratio (beam radius / mean element radius)", "-", lo=0.0, hi=2.0,
               open_lo=True)
        number(self.nu_mu, "nu_mu (micro Poisson ratio)", "-", lo=-1.0, hi=0.5, open_lo=True, open_hi=True)

    @property
    def G_mu(self) -> float:
        return self.E_mu / (2.0 * (1.0 + self.nu_mu))


@dataclass(frozen=True)
class Beams:
    """Geometry of the beams of a domain: one entry per bond (arrays of length m)."""

    bonds: np.ndarray  # (m, 2) element indices i < j
    length: np.ndarray  # (m,) centre distance L [m]
    frame: np.ndarray  # (m, 3, 3) rows e1 (along the beam), e2, e3
    radius: np.ndarray  # (m,) beam radius r_mu [m]
    params: BeamParameters

    @property
    def m(self) -> int:
        return len(self.bonds)

    @property
    def area(self) -> np.ndarray:
        return np.pi * self.radius**2

    @property
    def inertia(self) -> np.ndarray:
        """Second moment of area about either bending axis, ``pi r^4 / 4`` [m^4]."""
        return 0.25 * np.pi * self.radius**4

    @property
    def polar(self) -> np.ndarray:
        """Polar moment of area ``pi r^4 / 2`` [m^4]."""
        return 0.5 * np.pi * self.radius**4

    def dofs(self) -> np.ndarray:
        """(m, 12) global DOF indices: the 6 of element i, then the 6 of element j."""
        k = np.arange(DOF)
        return np.concatenate([DOF * self.bonds[:, :1] + k, DOF * self.bonds[:, 1:] + k], axis=1)


def local_frames(d: np.ndarray) -> np.ndarray:
    """Orthonormal frames ``(m, 3, 3)``, rows ``e1 = d / |d|``, ``e2``, ``e3`` (right-handed)."""
    e1 = d / np.linalg.norm(d, axis=1, keepdims=True)
    # helper axis: the global axis least aligned with e1
    helper = np.eye(3)[np.argmin(np.abs(e1), axis=1)]
    e2 = np.cross(e1, helper)
    e2 /= np.linalg.norm(e2, axis=1, keepdims=True)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=1)


def beams(domain, params: BeamParameters) -> Beams:
    """The beams of ``domain``'s bonds with micro parameters ``params``."""
    if domain.bonds is None:
        raise ValueError("the domain has no bonds yet: call with_contacts() first")
    b = domain.bonds
    d = domain.x[b[:, 1]] - domain.x[b[:, 0]]
    length = np.linalg.norm(d, axis=1)
    if np.any(length <= 0):
        raise ValueError("two bonded elements share a centre: a beam has zero length")
    radius = params.radius_ratio * 0.5 * (domain.r[b[:, 0]] + domain.r[b[:, 1]])
    return Beams(b, length, local_frames(d), radius, params)


def local_stiffness(bm: Beams) -> np.ndarray:
    """(m, 12, 12) stiffness of each beam in its local frame, DOFs ``(u1, v1, w1, tx1, ty1, tz1, u2, ...)``."""
    L, A, I, J = bm.length, bm.area, bm.inertia, bm.polar
    E, G = bm.params.E_mu, bm.params.G_mu
    k = np.zeros((bm.m, 12, 12))
    ax, tor = E * A / L, G * J / L
    b12, b6, b4, b2 = 12 * E * I / L**3, 6 * E * I / L**2, 4 * E * I / L, 2 * E * I / L
    for p, q, v in ((0, 0, ax), (0, 6, -ax), (6, 6, ax), (3, 3, tor), (3, 9, -tor), (9, 9, tor),
                    # bending in the (e1, e2) plane: v and theta_3
                    (1, 1, b12), (1, 5, b6), (1, 7, -b12), (1, 11, b6), (5, 5, b4), (5, 7, -b6), (5, 11, b2),
                    (7, 7, b12), (7, 11, -b6), (11, 11, b4),
                    # bending in the (e1, e3) plane: w and theta_2 (opposite sign convention)
                    (2, 2, b12), (2, 4, -b6), (2, 8, -b12), (2, 10, -b6), (4, 4, b4), (4, 8, b6), (4, 10, b2),
                    (8, 8, b12), (8, 10, b6), (10, 10, b4)):
        k[:, p, q] = v
        k[:, q, p] = v
    return k


def _to_local(bm: Beams, ue: np.ndarray) -> np.ndarray:
    """Global element DOFs ``(m, 12)`` -> local ``(m, 12)`` (each triple rotated by the frame)."""
    return np.einsum("mab,mkb->mka", bm.frame, ue.reshape(bm.m, 4, 3)).reshape(bm.m, 12)


def global_stiffness(bm: Beams) -> np.ndarray:
    """(m, 12, 12) beam stiffness in global axes: ``T^T k T`` with ``T = diag(R, R, R, R)``."""
    k = local_stiffness(bm).reshape(bm.m, 4, 3, 4, 3)
    R = bm.frame
    # K[a,i,b,j] = sum R[p,i] k[a,p,b,q] R[q,j]
    return np.einsum("mpi,mapbq,mqj->maibj", R, k, R, optimize=True).reshape(bm.m, 12, 12)


def assemble(bm: Beams, n: int, keep: np.ndarray | None = None) -> sp.csr_matrix:
    """Global stiffness ``(6 n, 6 n)`` [SI: N/m, N, N m] summed over the beams flagged in ``keep``."""
    ke = global_stiffness(bm)
    dofs = bm.dofs()
    if keep is not None:
        ke, dofs = ke[keep], dofs[keep]
    rows = np.repeat(dofs, 12, axis=1).ravel()
    cols = np.tile(dofs, (1, 12)).ravel()
    return sp.csr_matrix((ke.ravel(), (rows, cols)), shape=(DOF * n, DOF * n))


@dataclass(frozen=True)
class EndForces:
    """Beam end forces in the local frame (each array (m,)); tension and end-2 moments positive."""

    N: np.ndarray  # axial force, > 0 in tension [N]
    T: np.ndarray  # torque [N m]
    M: np.ndarray  # largest bending moment magnitude of the two ends [N m]


def end_forces(bm: Beams, u: np.ndarray) -> EndForces:
    """End forces of every beam for the global DOF vector ``u (6 n,)`` (rotations in rad)."""
    ul = _to_local(bm, u[bm.dofs()])
    f = np.einsum("mij,mj->mi", local_stiffness(bm), ul)
    m1 = np.hypot(f[:, 4], f[:, 5])
    m2 = np.hypot(f[:, 10], f[:, 11])
    return EndForces(f[:, 6], f[:, 9], np.maximum(m1, m2))


def stress(bm: Beams, u: np.ndarray, measure: str = "principal") -> np.ndarray:
    """Outer-fibre stress of every beam [Pa] (see the module docstring for the two measures)."""
    if measure not in STRESS_MEASURES:
        raise ValueError(f"stress measure must be one of {', '.join(STRESS_MEASURES)}, got {measure!r}")
    ef = end_forces(bm, u)
    sigma = ef.N / bm.area + bm.radius * ef.M / bm.inertia
    if measure == "normal":
        return sigma
    tau = np.abs(ef.T) * bm.radius / bm.polar
    return 0.5 * sigma + np.sqrt(0.25 * sigma**2 + tau**2)
