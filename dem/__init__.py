"""demfem's DEM electro-thermal engine: numpy/scipy, no gmsh, no FEM.

Packing (``pack``), contact graph (``Domain.with_contacts``), transmission-surface models (``surfaces``),
the resistor network (``solve_network``), and the shared linear-solver layer (``solvers``).
"""

from .contacts import DEFAULT_GAP, detect_contacts
from .containers import Box, Cylinder, Difference
from .domain import Domain
from .electrodes import FaceElectrode, electrodes, face_electrode, on_face, where
from .network import NetworkSolution, solve_network
from .packing import mean_radius, pack
from .quality import quality
from .surfaces import MODELS, TransportGraph, build

__all__ = ["Box", "Cylinder", "Difference", "DEFAULT_GAP", "detect_contacts", "Domain", "FaceElectrode", "electrodes",
           "face_electrode", "on_face", "where",
           "NetworkSolution", "solve_network", "mean_radius", "pack", "quality", "MODELS", "TransportGraph",
           "build"]
