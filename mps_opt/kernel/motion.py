"""Prescribed rigid motion of wall and dummy particles: rotation about an axis with omega(t), plus translation.

Positions are evaluated in closed form from the reference positions at t = 0 (angle and displacement are exact
integrals of the ramped speeds), so a wall that turns for thousands of steps does not drift or deform.
Ramps are a registry (name -> (shape s(x), integral of s) on x = t/T in [0, 1]): a spin-up from rest to the
final speed over `ramp_time` s. The kernel uses `at(t)` to put moving particles where they are at the end of
a step and to give them their velocity, which enters the viscous term (no slip on a moving wall), the
collision model (relative approach speed) and, through n* at the moved positions, the PPE source."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

RAMPS: dict[str, tuple] = {
    "step": (lambda x: 1.0, lambda x: x, lambda x: 0.0),
    "linear": (lambda x: x, lambda x: 0.5 * x * x, lambda x: 1.0),
    "cosine": (lambda x: 0.5 * (1.0 - math.cos(math.pi * x)),
               lambda x: 0.5 * (x - math.sin(math.pi * x) / math.pi),
               lambda x: 0.5 * math.pi * math.sin(math.pi * x)),
}
"""Spin-up shapes s(x) (speed / final speed at x = t/T), their integrals over [0, x] and derivatives ds/dx."""


def ramp_factor(t: float, ramp_time: float, ramp: str) -> tuple[float, float, float]:
    """(s(t), integral_0^t s dt', ds/dt in 1/s) for a ramp that reaches 1 at t = ramp_time (s); 0 = instant."""
    if ramp_time <= 0.0:
        return 1.0, t, 0.0
    shape, integral, slope = RAMPS[ramp]
    if t >= ramp_time:
        return 1.0, ramp_time * integral(1.0) + (t - ramp_time), 0.0
    x = t / ramp_time
    return shape(x), ramp_time * integral(x), slope(x) / ramp_time


def check_ramp(ramp: str) -> None:
    """Refuse a ramp shape that RAMPS does not name."""
    if ramp not in RAMPS:
        raise ValueError(f"ramp = {ramp!r}: allowed one of {', '.join(RAMPS)}")


@dataclass(frozen=True)
class RigidMotion:
    """Rigid motion of the particles `index`: rotation at omega(t) = omega * s(t/ramp_time) (rad/s) about `axis`
    through `centre` (m; in 2D the axis is normal to the plane and `axis` is ignored), then translation at
    velocity(t) = velocity * s(t/ramp_time) (m/s). `reference` are the particles' positions at t = 0."""

    index: np.ndarray
    reference: np.ndarray
    centre: np.ndarray
    omega: float = 0.0
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    velocity: np.ndarray | None = None
    ramp_time: float = 0.0
    ramp: str = "cosine"

    def __post_init__(self):
        check_ramp(self.ramp)

    def angular_speed(self, t: float) -> float:
        """omega(t) in rad/s."""
        return self.omega * ramp_factor(t, self.ramp_time, self.ramp)[0]

    def angular_acceleration(self, t: float) -> float:
        """d omega/dt at t (rad/s^2)."""
        return self.omega * ramp_factor(t, self.ramp_time, self.ramp)[2]

    def angle(self, t: float) -> float:
        """Rotation angle at t (rad), the exact integral of omega(t)."""
        return self.omega * ramp_factor(t, self.ramp_time, self.ramp)[1]

    def _rotation(self, theta: float, dim: int) -> np.ndarray:
        c, si = math.cos(theta), math.sin(theta)
        if dim == 2:
            return np.array([[c, -si], [si, c]])
        k = np.asarray(self.axis, dtype=float)
        k = k / np.linalg.norm(k)
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        return np.eye(3) + si * kx + (1.0 - c) * (kx @ kx)  # Rodrigues

    def _shift(self, t: float, dim: int) -> np.ndarray:
        if self.velocity is None:
            return np.zeros(dim)
        return np.asarray(self.velocity, dtype=float) * ramp_factor(t, self.ramp_time, self.ramp)[1]

    def carry(self, points: np.ndarray, t0: float, t1: float) -> np.ndarray:
        """Points (m) moved rigidly as the walls move from t0 to t1 (all of them, fluid included)."""
        dim = points.shape[1]
        rot = self._rotation(self.angle(t1) - self.angle(t0), dim)
        c0 = self.centre + self._shift(t0, dim)
        return (points - c0) @ rot.T + self.centre + self._shift(t1, dim)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) of the moving particles at time t (s)."""
        s, integral, _ = ramp_factor(t, self.ramp_time, self.ramp)
        dim = self.reference.shape[1]
        r = (self.reference - self.centre) @ self._rotation(self.omega * integral, dim).T
        om = self.omega * s
        if dim == 2:
            vel = om * np.stack([-r[:, 1], r[:, 0]], axis=1)
        else:
            k = np.asarray(self.axis, dtype=float)
            vel = om * np.cross(k / np.linalg.norm(k), r)
        if self.velocity is not None:
            vel = vel + np.asarray(self.velocity, dtype=float) * s
        return r + self.centre + self._shift(t, dim), vel


@dataclass(frozen=True)
class BodyMotions:
    """Several rigid bodies, each with its own RigidMotion over a disjoint set of particle indices, behind the
    interface the kernel uses for one (`index`, `at(t)`, `carry`). Particles of no motion (fluid, fixed bodies)
    are not moved. `index` is the motions' indices in order, and `at(t)` returns positions (m) and velocities
    (m/s) in that same order: each body's own rotation (about any axis in 3D) and translation.

    `carry` feeds the Verlet-list reuse check (kernel.timestep._ensure_list), which is sound only when every
    particle is measured in one common rigid frame: |r_i - r_j| changes by at most the two displacements from
    that frame. With one motion that frame is the motion's own (all points carried, as RigidMotion.carry does, so
    a turning vessel with co-turning fluid keeps its lists). With several motions no single frame fits, and
    carrying each body by its own motion would hide the sliding of one body past the fluid or another body:
    a wall particle that came within the kernel radius of a fluid particle since the build would be missing
    from its list (tests/test_body_motions.py shows the pair). So carry is then the identity, i.e. the plain
    displacement check: lists are rebuilt once any particle, a body's included, has moved skin/2."""

    motions: tuple
    index: np.ndarray = field(init=False)

    def __post_init__(self):
        motions = tuple(self.motions)
        if not motions or not all(isinstance(m, RigidMotion) for m in motions):
            raise ValueError("BodyMotions: needs one or more RigidMotion")
        index = np.concatenate([np.asarray(m.index, dtype=np.int64).reshape(-1) for m in motions])
        if np.unique(index).size != index.size:
            raise ValueError("BodyMotions: the motions' particle index sets overlap; a particle can follow one "
                             "body only")
        object.__setattr__(self, "motions", motions)
        object.__setattr__(self, "index", index)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) of every moving particle at time t (s), in the order of `index`."""
        parts = [m.at(t) for m in self.motions]
        return np.concatenate([p for p, _ in parts]), np.concatenate([v for _, v in parts])

    def carry(self, points: np.ndarray, t0: float, t1: float) -> np.ndarray:
        """Points (m) in the common frame of the list check from t0 to t1 (class docstring): carried by the one
        motion, or unchanged when there are several."""
        if len(self.motions) == 1:
            return self.motions[0].carry(points, t0, t1)
        return points


@dataclass(frozen=True)
class SlidingSurface:
    """Wall particles whose surface slides along itself: they keep their positions and carry the velocity
    `velocity` * s(t/ramp_time) (m/s), which enters the viscous term as a moving no-slip wall. Exact for a surface
    that is invariant along the velocity (a wall along a periodic axis: the unrolled roller of scenes.seal_slab),
    and it keeps the Verlet lists of the walls (carry is the identity)."""

    index: np.ndarray
    reference: np.ndarray
    velocity: np.ndarray
    ramp_time: float = 0.0
    ramp: str = "cosine"

    def __post_init__(self):
        check_ramp(self.ramp)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) of the sliding particles at time t (s)."""
        s = ramp_factor(t, self.ramp_time, self.ramp)[0]
        vel = np.broadcast_to(np.asarray(self.velocity, dtype=float) * s, self.reference.shape).copy()
        return self.reference.copy(), vel

    def carry(self, points: np.ndarray, t0: float, t1: float) -> np.ndarray:
        """The particles do not move: the list check measures plain displacements."""
        return points


@dataclass(frozen=True)
class SwirlSurface:
    """Wall particles of a 2.5D section's turning body: their circumferential velocity (the State.swirl of the
    walls, m/s) is `speed` * s(t/ramp_time), the moving no-slip data of the swirl's viscous diffusion; the
    particles themselves stay put (the body turns about an axis in the plane's normal direction, into itself).

    axis: height (m, the section's y) of the rotation axis, which lies above the section (radius r = axis - y > 0
    at every particle): the fluid then also feels the curvature of its swirl, the centrifugal acceleration w^2/r
    away from the axis (-y) and the conservation of its angular momentum r w as it moves in the plane
    (kernel.timestep.advance). None: a flat gap, both dropped."""

    index: np.ndarray
    speed: float
    ramp_time: float = 0.0
    ramp: str = "cosine"
    axis: float | None = None

    def __post_init__(self):
        check_ramp(self.ramp)

    def at(self, t: float) -> float:
        """The walls' swirl (m/s) at time t (s)."""
        return float(self.speed * ramp_factor(t, self.ramp_time, self.ramp)[0])
