"""Exact area of the surface of an infinite circular cylinder inside a convex polytope (numba kernels).

Problem
-------
Given half-spaces ``nrm[p] . x <= d[p]`` (``p < k``) and the cylinder surface
``{x : |(x - b) x a| = R}`` (a point ``b`` on the axis, unit direction ``a``, radius ``R > 0``), return

    A = area( {x : |(x - b) x a| = R}  ∩  {x : nrm[p] . x <= d[p] for all p < k} ).

Units: none.  Everything is dimensionless; the caller scales (e.g. lengths in units of the mean sphere
radius, so A is in rbar^2).  Coordinates of order 1-100 and R of order 1-100 are the intended range.

Method (exact up to round-off)
------------------------------
Parametrise the surface by ``x = b + R (cos φ u + sin φ v) + z a`` with ``(u, v, a)`` orthonormal; the area
element is ``R dφ dz``.  A half-space becomes ``α z <= β - γ cos φ - δ sin φ`` with ``α = n.a``,
``β = d - n.b``, ``γ = R n.u``, ``δ = R n.v``:

* ``|α| > PARALLEL_EPS |n|``: a bound ``f(φ) = p + q cos φ + r sin φ`` (``p = β/α, q = -γ/α, r = -δ/α``) on
  ``z``, an upper bound ``z <= f`` if ``α > 0``, a lower bound ``z >= f`` if ``α < 0``;
* ``|α| <= PARALLEL_EPS |n|`` (plane parallel to the axis): a constraint on φ alone,
  ``γ cos φ + δ sin φ <= β``; always true if ``β >= hypot(γ, δ)`` (dropped), never (up to a set of measure
  zero) if ``β <= -hypot(γ, δ)`` (the area is 0).

The covered length along the axis is ``L(φ) = max(0, min_upper f - max_lower f)`` where the φ-constraints
hold (0 elsewhere), and ``A = R ∫_0^{2π} L(φ) dφ``.  Breakpoints are the crossings of every pair of bounds
(``Δp + Δq cos φ + Δr sin φ = 0``, i.e. ``φ = θ ± acos(-Δp / ρ)``, ``θ = atan2(Δr, Δq)``,
``ρ = hypot(Δq, Δr)``) and the roots of the φ-constraints.  Between consecutive breakpoints the active
upper bound ``i``, the active lower bound ``j`` and the feasibility are those at the midpoint ``m``, and
the integral of ``f_i - f_j`` over ``[m - h, m + h]`` is, in closed form and without cancellation,

    2 sin(h) L(m) + 2 Δp (h - sin h),        Δp = p_i - p_j

(``h - sin h`` by its Taylor series for ``h <= 1``).  Bounds that can never be active (an upper bound with
``p - hypot(q, r)`` above some upper bound's ``p + hypot(q, r)``, likewise for lower bounds) are dropped
first, and if some upper bound lies below some lower bound for all φ the area is 0 at once.

Degenerate cases
----------------
* Unbounded along the axis (no upper or no lower bound while the φ-constraints leave a set of positive
  length): ``+inf``.  ``k = 0`` gives ``+inf``.  If the φ-constraints leave nothing, 0 (even unbounded).
* ``R <= 0``: 0.  ``a`` is normalised here (it must be non-zero); ``nrm`` rows need not be unit (the
  parallel test is relative to ``|n|``); a zero row means ``0 <= d``: ignored if true, area 0 if not.
* Tangencies (a plane touching the cylinder along a line, bounds touching without crossing) are
  measure-zero and contribute nothing; a nearly parallel plane (``|α|`` just above the threshold) is kept
  as a steep bound, whose large coefficients only act on a φ-interval of width ~ |α| and so cost no
  accuracy in the area.

Cost: O(k^2) breakpoints, O(k) work per sub-interval, i.e. O(k^3) worst case; one set of small buffers is
allocated per call.
"""

import math

import numba
import numpy as np

#: a half-space is parallel to the axis (a constraint on φ only) when |n . a| <= PARALLEL_EPS |n|
PARALLEL_EPS = 1e-14

_TWO_PI = 2.0 * math.pi
# 1/3!, 1/5!, ..., 1/19!: h - sin h = h^3 (1/3! - h^2/5! + ...), truncation < 1e-19 relative for h <= 1
_HS = np.array([1.0 / math.factorial(2 * j + 3) for j in range(9)])


@numba.njit(cache=True)
def _h_minus_sin(h):  # pragma: no cover - compiled
    """h - sin(h) for h >= 0, without cancellation for small h."""
    if h > 1.0:
        return h - math.sin(h)
    h2 = h * h
    s = 0.0
    for j in range(_HS.shape[0] - 1, -1, -1):
        s = _HS[j] - h2 * s
    return h * h2 * s


@numba.njit(cache=True)
def _heapsort(x, n):  # pragma: no cover - compiled
    """Sort x[:n] in place (ascending); compiles much faster than np.sort."""
    for start in range(n // 2 - 1, -1, -1):
        _sift(x, start, n)
    for end in range(n - 1, 0, -1):
        tmp = x[0]
        x[0] = x[end]
        x[end] = tmp
        _sift(x, 0, end)


@numba.njit(cache=True)
def _sift(x, root, n):  # pragma: no cover - compiled
    v = x[root]
    while True:
        c = 2 * root + 1
        if c >= n:
            break
        if c + 1 < n and x[c + 1] > x[c]:
            c += 1
        if x[c] <= v:
            break
        x[root] = x[c]
        root = c
    x[root] = v


@numba.njit(cache=True)
def _area(nrm, d, p0, p1, b, a, R):  # pragma: no cover - compiled
    """Area of the cylinder surface inside the half-spaces nrm[p] . x <= d[p], p0 <= p < p1."""
    if R <= 0.0:
        return 0.0
    # orthonormal frame (u, v, a)
    an = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    a0 = a[0] / an
    a1 = a[1] / an
    a2 = a[2] / an
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    if abs(a0) <= abs(a1) and abs(a0) <= abs(a2):
        e0 = 1.0
    elif abs(a1) <= abs(a2):
        e1 = 1.0
    else:
        e2 = 1.0
    ea = e0 * a0 + e1 * a1 + e2 * a2
    u0 = e0 - ea * a0
    u1 = e1 - ea * a1
    u2 = e2 - ea * a2
    un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    u0 /= un
    u1 /= un
    u2 /= un
    v0 = a1 * u2 - a2 * u1
    v1 = a2 * u0 - a0 * u2
    v2 = a0 * u1 - a1 * u0

    k = p1 - p0
    P = np.empty(k)   # bounds f = P + Q cos φ + S sin φ
    Q = np.empty(k)
    S = np.empty(k)
    M = np.empty(k)   # amplitude hypot(Q, S)
    up = np.empty(k, dtype=np.bool_)
    G = np.empty(k)   # φ-constraints G cos φ + D sin φ <= B
    D = np.empty(k)
    B = np.empty(k)
    nb = 0
    nphi = 0
    for p in range(p0, p1):
        n0 = nrm[p, 0]
        n1 = nrm[p, 1]
        n2 = nrm[p, 2]
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        al = n0 * a0 + n1 * a1 + n2 * a2
        be = d[p] - (n0 * b[0] + n1 * b[1] + n2 * b[2])
        ga = R * (n0 * u0 + n1 * u1 + n2 * u2)
        de = R * (n0 * v0 + n1 * v1 + n2 * v2)
        if abs(al) <= PARALLEL_EPS * nn:
            rho = math.hypot(ga, de)
            if be >= rho:
                continue            # holds for every φ
            if be <= -rho:
                return 0.0          # holds for no φ (or a single one)
            G[nphi] = ga
            D[nphi] = de
            B[nphi] = be
            nphi += 1
        else:
            P[nb] = be / al
            Q[nb] = -ga / al
            S[nb] = -de / al
            M[nb] = math.hypot(Q[nb], S[nb])
            up[nb] = al > 0.0
            nb += 1

    # quick reject and pruning of bounds that are never active
    umin = np.inf   # min over upper bounds of their maximum
    lmax = -np.inf  # max over lower bounds of their minimum
    nu = 0
    nl = 0
    for i in range(nb):
        if up[i]:
            nu += 1
            umin = min(umin, P[i] + M[i])
        else:
            nl += 1
            lmax = max(lmax, P[i] - M[i])
    if nu > 0 and nl > 0 and umin < lmax:
        return 0.0                  # some upper bound lies below some lower bound for every φ
    m = 0
    for i in range(nb):
        if up[i]:
            if P[i] - M[i] > umin:
                continue
        elif P[i] + M[i] < lmax:
            continue
        P[m] = P[i]
        Q[m] = Q[i]
        S[m] = S[i]
        up[m] = up[i]
        m += 1
    nb = m

    # breakpoints in [0, 2π]
    t = np.empty(nb * (nb - 1) + 2 * nphi + 1)
    nt = 0
    for i in range(nb):
        for j in range(i + 1, nb):
            dp = P[i] - P[j]
            dq = Q[i] - Q[j]
            dr = S[i] - S[j]
            rho = math.hypot(dq, dr)
            if rho == 0.0 or abs(dp) >= rho:
                continue            # no crossing (or a tangency)
            th = math.atan2(dr, dq)
            c = math.acos(-dp / rho)
            t[nt] = (th + c) % _TWO_PI
            t[nt + 1] = (th - c) % _TWO_PI
            nt += 2
    for i in range(nphi):
        rho = math.hypot(G[i], D[i])
        th = math.atan2(D[i], G[i])
        c = math.acos(B[i] / rho)
        t[nt] = (th + c) % _TWO_PI
        t[nt + 1] = (th - c) % _TWO_PI
        nt += 2
    if nt == 0:
        t[0] = 0.0
        nt = 1
    _heapsort(t, nt)

    total = 0.0
    for s in range(nt):
        f0 = t[s]
        f1 = t[s + 1] if s + 1 < nt else t[0] + _TWO_PI
        w = f1 - f0
        if w <= 0.0:
            continue
        h = 0.5 * w
        mid = f0 + h
        cm = math.cos(mid)
        sm = math.sin(mid)
        ok = True
        for i in range(nphi):
            if G[i] * cm + D[i] * sm > B[i]:
                ok = False
                break
        if not ok:
            continue
        if nu == 0 or nl == 0:
            return np.inf           # unbounded along the axis on a set of positive length
        fu = np.inf
        fl = -np.inf
        iu = -1
        il = -1
        for i in range(nb):
            f = P[i] + Q[i] * cm + S[i] * sm
            if up[i]:
                if f < fu:
                    fu = f
                    iu = i
            elif f > fl:
                fl = f
                il = i
        L = fu - fl
        if L <= 0.0:
            continue
        total += 2.0 * math.sin(h) * L + 2.0 * (P[iu] - P[il]) * _h_minus_sin(h)
    return R * total


@numba.njit(cache=True)
def cylinder_area(nrm, d, k, b, a, R):  # pragma: no cover - compiled
    """Area of ``{x : |(x - b) x a| = R} ∩ {x : nrm[p] . x <= d[p], p < k}`` (see the module docstring).

    nrm : (>=k, 3) float64, outward normals (unit in practice);  d : (>=k,) float64;  k : int
    b : (3,) a point on the axis;  a : (3,) axis direction (normalised here);  R : radius
    Returns a float: the area (dimensionless, in the units of the inputs squared), ``+inf`` if the
    surface inside the half-spaces is unbounded along the axis, 0 if it is empty or ``R <= 0``.
    """
    return _area(nrm, d, np.int64(0), np.int64(k), b, a, R)
