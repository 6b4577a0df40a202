"""Geometry for machinery scenes: signed-distance solids, STL import, wall / dummy / fluid lattice particles.

A pure library below the scenes (it imports only the kernel's particle type codes and parameter specs):
`solids` (primitives and booleans), `stl` (closed-mesh import -> signed distance, needs numpy-stl),
`walls` (lattice particles from any solid)."""
from __future__ import annotations

from .solids import (Box, Complement, Cylinder, Difference, HelicalRib, Intersection, Plane, RingRib, Solid, Tube,
                     Union)
from .stl import MeshError, MeshSolid, load_stl
from .walls import dummy_layers_for, fluid_particles, lattice_points, scene_particles, wall_particles

__all__ = ["Solid", "Box", "Plane", "Cylinder", "Tube", "RingRib", "HelicalRib", "Union", "Intersection",
           "Difference", "Complement", "MeshSolid", "MeshError", "load_stl", "lattice_points", "wall_particles",
           "fluid_particles", "scene_particles", "dummy_layers_for"]
