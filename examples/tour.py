"""A scene in Python: a copper bar with 1 mV across it, both DEM models against the FEM reference.

    .venv/bin/python examples/tour.py        # -> reports/tour/report.md
"""

from geometry import Shape, from_shapes
from workbench.runner import run_scene
from workbench.scene import Electrode, FemPlan, Scene, Sweep

if __name__ == "__main__":  # the runner's worker processes import this file again: run the scene once
    bar = from_shapes("bar", [Shape("box", {"corner_m": (0, 0, 0), "size_m": (4e-3, 1e-3, 1e-3)})],
                      faces={"in": lambda p: p[0] > 4e-3 - 1e-9, "out": lambda p: p[0] < 1e-9})
    scene = Scene(name="tour", solid=bar, material="COPPER",
                  electrodes={"in": Electrode("in", potential_V=1e-3), "out": Electrode("out", potential_V=0.0)},
                  sweep=Sweep(sizes=(1000, 2000), seeds=(1,)), fem=FemPlan(orders=(1,), levels=3))  # P1: exact here
    df = run_scene(scene, jobs=2)  # results.csv, report.md and the plots under reports/tour/
    print(df[df.quantity == "resistance_ohm"].groupby("model").rel_error.mean())
