"""The container in units of rbar (its lengths rounded, so that a packing is the same at every scale) and the
final projection of every sphere inside the solid as given."""

from __future__ import annotations

import numpy as np

from ..containers import sdf_gradient_of

CANONICAL_GRID = 2.0**-20  # [rbar]: the container's lengths in units of rbar are rounded to multiples of it


def in_rbar_units(container, rbar):
    """The container in units of ``rbar``, its lengths rounded to multiples of :data:`CANONICAL_GRID`: the
    same solid at any scale gives the same bits, so the quench (chaotic: a last-bit difference grows ~e-fold
    every 6.5 iterations to per-cent differences in the positions) gives the same packing, to round-off.  The
    rounding moves the walls by at most 2**-21 rbar; the final projection puts every sphere inside the solid
    as given.  A container without ``scaled`` is divided by rbar at each query instead."""
    if callable(getattr(container, "scaled", None)):
        return container.scaled(1.0 / rbar, CANONICAL_GRID)
    return Rescaled(container, rbar)


class Rescaled:
    """A container seen in units of ``rbar``: each query scaled to metres and back."""

    def __init__(self, container, rbar):
        self.container, self.rbar = container, rbar
        self.bounds = tuple(np.asarray(b, float) / rbar for b in container.bounds)
        if hasattr(container, "sdf_gradient"):
            self.sdf_gradient = lambda p: container.sdf_gradient(p * rbar)
        if hasattr(container, "near"):
            self.near = self._near
        if hasattr(container, "sdf_within"):
            self.sdf_within = lambda p, bound, deeper=False: container.sdf_within(p * rbar, bound * rbar,
                                                                                  deeper) / rbar

    def sdf(self, p):
        return self.container.sdf(p * self.rbar) / self.rbar

    def _near(self, p, skin, d, radius=None):
        local = self.container.near(p * self.rbar, skin * self.rbar, d * self.rbar,
                                    radius=None if radius is None else radius * self.rbar)

        def wall(q):
            s_m, g = local(q * self.rbar)
            return s_m / self.rbar, g

        return wall


#: [rbar] how far inside the rounded container (:func:`in_rbar_units`) a sphere must lie, by an upper bound of
#: its distance, to be known inside the container as given (the rounding moves the walls by 2**-21 rbar at most)
KNOWN_INSIDE = 1e-4


def project_inside(frame, x, r, rounds=100, upper=None):
    """Move every element whose sphere pokes out back inside ``frame`` (a container in rbar units):
    ``sdf(x_i) <= -r_i`` for all i.  ``upper``: an upper bound of each element's signed distance in the
    rounded container (the quench's); a sphere deeper than :data:`KNOWN_INSIDE` by it is not asked.

    Each round steps the protruding elements along the gradient by their protrusion and a margin.  In a wedge
    between two faces (the corners of a box, the edges of a CAD part) the steps alternate between the faces and
    the protrusion falls by |cos| of the angle between their normals a round: a right angle takes two rounds,
    an acute wedge more; after ``rounds`` rounds the margin grows threefold a round (to 1e-3 rbar at most)
    until every element is in."""
    x = x.copy()
    margin = 1e-9
    if upper is None:
        pen = frame.sdf(x) + r
    else:
        pen = np.full(len(r), -np.inf)
        ask = np.nonzero(upper + r > -KNOWN_INSIDE)[0]
        pen[ask] = frame.sdf(x[ask]) + r[ask]
    for k in range(rounds + 20):
        out = np.nonzero(pen > -margin)[0]
        if len(out) == 0:
            return x, r
        if k >= rounds:
            margin = min(3.0 * margin, 1e-3)
        x[out] -= (pen[out] + 2 * margin)[:, None] * sdf_gradient_of(frame, x[out])
        pen[out] = frame.sdf(x[out]) + r[out]  # only these moved
    if np.any(pen > 0):
        raise RuntimeError(f"{int(np.sum(pen > 0))} elements could not be moved inside the container "
                           f"(largest protrusion {pen.max():.3g} rbar): is its signed distance exact inside?")
    return x, r
