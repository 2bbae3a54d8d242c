"""A user's own scene, scripted with the public API: an L-shaped bracket, not one of the built-in solids.

An L-shaped bus bar (two 4 x 1 x 1 mm arms, AISI 304L) built as a gmsh OpenCASCADE model, packed with
discrete elements, 1 V between the end faces of its arms (chosen by named faces and by a predicate on
positions), solved, its resistance read and its potential field exported for ParaView.

Run: ``.venv/bin/python examples/bracket.py [N]``.  Used as a test (tests/test_examples.py).
"""

import sys

import dem
from geometry import from_occ
from materials import STEEL_304L

MM = 1e-3


def bracket_builder():
    import gmsh

    a = gmsh.model.occ.addBox(0, 0, 0, 4 * MM, 1 * MM, 1 * MM)
    b = gmsh.model.occ.addBox(0, 0, 0, 1 * MM, 4 * MM, 1 * MM)
    gmsh.model.occ.fuse([(3, a)], [(3, b)])


def main(n: int = 3000, out: str = "bracket.vtp") -> float:
    solid = from_occ("bracket", bracket_builder,
                     faces={"end_x": lambda p: abs(p[0] - 4 * MM) < 1e-9,
                            "end_y": lambda p: abs(p[1] - 4 * MM) < 1e-9})
    container = solid.container()  # triangulated surface -> exact signed distance
    domain = dem.pack(container, n=n, seed=1).with_contacts()
    graph = dem.build(domain, "dem-paper")
    source = dem.on_face(domain, container, "end_x")  # a named face ...
    ground = dem.where(domain, lambda x: x[:, 1] > 4 * MM - 1.01 * domain.r)  # ... or a predicate
    sol = dem.solve_network(graph, rho_e=STEEL_304L.rho_e,
                            potentials={"source": (source, 1.0), "ground": (ground, 0.0)})
    domain.export_vtp(out, point_data={"potential_V": sol.potential_V})
    print(f"{domain.n} elements, R = {sol.resistance_ohm:.4e} ohm, {sol.n_floating} floating, "
          f"KCL residual {sol.kcl_residual:.1e} -> {out}")
    return sol.resistance_ohm


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3000)
