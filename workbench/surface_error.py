"""A solid's triangulated surface (what the DEM packs against) against the CAD solid it approximates: the
relative errors of its volume and face areas as rows, and as a report table."""

from __future__ import annotations

from . import quantities
from .case import row


def geometry_rows(container) -> list[dict]:
    """``geometric_error@volume`` and ``geometric_error@area@<face>``: the triangulated surface the DEM packs
    against the CAD solid it approximates (relative errors; 0 to round-off on planar parts)."""
    if not hasattr(container, "geometric_error"):
        return []
    rows = [row(quantities.name("geometric_error", at=k), v) for k, v in container.geometric_error().items()]
    return rows + [row("surface_triangles", len(container.t))]


def geometry_section(df) -> list[str]:
    """A Markdown table of the geometric error rows (mean over points: the surface is the same for all)."""
    p = quantities.parsed(df.quantity)
    g = df[p.figure == "geometric_error"].assign(what=p["at"][p.figure == "geometric_error"])
    if g.empty:
        return []
    tri = df[df.quantity == "surface_triangles"].value
    out = ["## The triangulated surface against the CAD solid", "",
           f"The DEM packs and clips by a triangulation of the CAD surface ({int(tri.mean()) if len(tri) else '?'} "
           "triangles); dem-laguerre's cells fill that triangulated solid exactly, so what separates it from the "
           "CAD solid is the triangulation's own error:", "", "| | relative error |", "|---|---|"]
    for what, v in g.groupby("what").value.mean().items():
        out.append(f"| {what.replace('area@', 'area of face ')} | {v:+.2e} |")
    return out + [""]
