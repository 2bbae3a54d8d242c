"""The one list of the built-in cases: name -> (module defining ``CASE``, one line for ``make help``).

The command line (``demfem list``, ``demfem report``), the Makefile's per-case targets and ``make help`` all
read this table, so a new case is added here and nowhere else. Standard library only: the Makefile reads it
with the system Python, before the virtual environment exists (``python3 -m cases.registry names``).
"""

from __future__ import annotations

import sys

#: name -> (module defining CASE, what ``make <name>`` runs); in the order ``make report`` runs them
CASES: dict[str, tuple[str, str]] = {
    "rod": ("cases.rod", "uniform-field rod sweep (paper section 3.1, table III)"),
    "plate": ("cases.plate", "non-uniform field in a plate vs FEM (paper 3.2, fig. 9)"),
    "joule-rod": ("cases.joule_rod", "Joule heating of the rod vs theory (paper 3.3, fig. 11)"),
    "notch": ("cases.notch", "constriction: resistance, notch temperature, profiles vs FEM (paper 3.3, figs. 12-14)"),
    "torsion": ("cases.torsion", "pin torsion: cracks raise the resistance (paper 4, fig. 16)"),
    "stability": ("cases.stability",
                  "explicit/implicit steps past the stability limit, tiny domains, extreme resistivity"),
    "bus-bar": ("cases.bus_bar", "a CAD part from STEP: a U-shaped bus bar (non-convex) vs FEM"),
    "ring": ("cases.ring", "a curved CAD solid: a quarter torus vs its closed form"),
    "joule-rod-coupled": ("cases.joule_rod_coupled", "rho_e(T): the rod voltage- and current-driven vs closed forms"),
    "fin": ("cases.fin", "a Joule-heated fin: ends held, side cooled (convection), steady and transient vs FEM"),
    "notch-coupled": ("cases.notch_coupled",
                      "the notch with rho_e(T) vs the coupled FEM, and what constant properties miss"),
    "contact": ("cases.contact", "copper against steel end to end: contact resistance and conductance vs closed forms"),
    "two-metal-plate": ("cases.two_metal_plate",
                        "a steel plate with a copper insert: two metals along a curved interface vs FEM"),
}


def module(name: str) -> str:
    """The module defining the built-in case ``name``; KeyError when there is none."""
    return CASES[name][0]


def main(argv: list[str]) -> int:
    """``names``: the case names on one line (the Makefile's targets); ``help``: ``make help``'s lines."""
    if argv == ["names"]:
        print(" ".join(CASES))
    elif argv == ["help"]:
        for name, (_, text) in CASES.items():
            print(f"make {name:18s} {text}")
    else:
        print("usage: python3 -m cases.registry {names,help}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
