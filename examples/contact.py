"""Two bodies in contact, from Python (the README's "Several bodies" section): copper against steel, a contact
resistance and a thermal contact conductance on the joint; both engines.

    .venv/bin/python examples/contact.py
"""

from __future__ import annotations

import dem
from common.thermal import ROOM_TEMPERATURE_K, STEADY, Boundary, Drive
from fem_reference import solve_conduction, solve_heat
from geometry import contact_bars
from materials import COPPER, STEEL_304L, Bodies, Contact


def main(n: int = 5000, h: float = 1e-3) -> dict:
    solid = contact_bars()          # copper z < 10 mm, steel above: Solid(bodies={"copper": ..., "steel": None})
    bar = solid.container()
    bodies = Bodies({"copper": COPPER, "steel": STEEL_304L},
                    {("copper", "steel"): Contact(r_c_ohm_m2=1e-8, h_c_W_m2K=2e4)})
    domain = dem.pack(bar, n=n, seed=1).with_contacts()
    graph, mat = dem.join(dem.build(domain, "dem-laguerre", bar), domain, bodies, solid.regions())
    ends = dem.electrodes(graph, domain, bar, {"top": ("top", 0.09), "bottom": ("bottom", 0.0)})   # ~100 A
    sol = dem.solve_network(graph, mat.constant("rho_e"), ends)      # R = (rho_1 l_1 + r_c + rho_2 l_2) / A
    jump = graph.layout.jump(graph.pairs, sol.branch_current_A, "electrical")   # {("copper", "steel"): V_cu - V_st}
    held = {f: (dem.face_electrode(graph, f), ROOM_TEMPERATURE_K) for f in ("top", "bottom")}
    res = dem.thermal.simulate_coupled(graph, mat, Drive(ends), stepping=STEADY, boundary=Boundary(held))  # ends held
    fem = solve_conduction(solid.mesh(h, order=2), bodies, {"top": ("top", 0.09), "bottom": ("bottom", 0.0)},
                           order=2)
    heat = solve_heat(fem, bodies, fixed={f: (f, ROOM_TEMPERATURE_K) for f in ("top", "bottom")})   # steady
    out = {"R_dem_ohm": sol.resistance_ohm, "R_fem_ohm": fem.resistance_ohm,
           "jump_dem_V": jump[("copper", "steel")], "jump_fem_V": fem.jump_V("copper", "steel"),
           "max_dem_K": float(res.max_K[-1]), "max_fem_K": float(heat.temperature_K.max()),
           "contact_heat_fem_W": heat.contact_heat_W}
    for k, v in out.items():
        print(f"{k:20s} {v:.6g}")
    return out


if __name__ == "__main__":
    main()
