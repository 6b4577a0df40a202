"""Particle type codes shared by the kernel, scenes and output (one byte per particle)."""

FLUID = 0
"""Fluid particle: moves, carries pressure (Dirichlet p = 0 when on the free surface)."""
WALL = 1
"""Wall particle: prescribed motion, pressure solved in the PPE (Neumann condition implicitly)."""
DUMMY = 2
"""Dummy particle: prescribed motion, counts only in the number density (fills the wall's kernel support)."""

LOST = 3
"""Fluid particle that left the scene box: out of the flow for good, parked at rest far from every other particle
(no neighbours, so every operator ignores it), counted as volume loss (kernel.escape)."""

TYPE_NAMES = {FLUID: "fluid", WALL: "wall", DUMMY: "dummy", LOST: "lost"}


def jittered_fluid(pos, ptype, amplitude: float, seed: int):
    """Positions with every fluid particle moved by an independent uniform offset in [-amplitude, amplitude]
    per coordinate (m), drawn from numpy's PCG64 with ``seed``; walls stay on their lattice. One seed, one
    realisation: the draw depends only on the seed and the particle count and order, so it is bit-identical."""
    import numpy as np

    rng = np.random.default_rng(seed)
    out = np.array(pos, dtype=np.float64, copy=True)
    fluid = ptype == FLUID
    out[fluid] += rng.uniform(-amplitude, amplitude, size=(int(fluid.sum()), out.shape[1]))
    return out
