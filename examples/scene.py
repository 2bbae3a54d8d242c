"""A scene from Python: the bracket of ``bracket.toml`` declared as an object, run by both DEM models and the
FEM reference, with the same results.csv, report.md and plots a scene file gets.

    .venv/bin/python examples/scene.py

Faces may be Python functions here (a scene file takes surface tags and selectors only).
"""

from common.thermal import ROOM_TEMPERATURE_K
from geometry import Shape, from_shapes
from materials import Material
from workbench.runner import run_scene
from workbench.scene import Electrode, FemPlan, Joule, Measure, Scene, Sweep

COPPER = Material("copper", rho_e=1.7e-8, rho_c=8960.0, c=385.0, lam=400.0)


def bracket(sizes=(2000, 5000), seeds=(1, 2, 3), fem=None) -> Scene:
    solid = from_shapes("bracket", [Shape("box", {"corner_m": (0, 0, 0), "size_m": (4e-3, 1e-3, 1e-3)}),
                                    Shape("box", {"corner_m": (0, 0, 0), "size_m": (1e-3, 4e-3, 1e-3)})],
                        faces={"end_x": lambda p: abs(p[0] - 4e-3) < 1e-9, "end_y": lambda p: abs(p[1] - 4e-3) < 1e-9})
    return Scene(name="bracket-py", solid=solid, material=COPPER,
                 electrodes={"in": Electrode("end_x", current_A=50.0), "out": Electrode("end_y", potential_V=0.0)},
                 joule=Joule(t_end_s=0.05, fixed_K={"end_y": ROOM_TEMPERATURE_K}),
                 measure=Measure(points={"corner": (0.5e-3, 0.5e-3, 0.5e-3)}, faces={"hot_end": "end_x"}),
                 sweep=Sweep(sizes=tuple(sizes), seeds=tuple(seeds)),
                 fem=fem or FemPlan(orders=(2,), h_m={2: (2.8e-4, 2e-4, 1.4e-4)}))


def main(out=None, **kw):
    scene = bracket(**kw)
    df = run_scene(scene, out=out, jobs=1)   # reports/bracket-py/ by default
    r = df[df.quantity == "resistance_ohm"].groupby("model").rel_error.mean()
    print(r)
    return df


if __name__ == "__main__":
    main()
