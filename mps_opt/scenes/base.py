"""What every scene hands to the run loop: particles, scales, bounding box and a metric sampler."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np


@dataclass(frozen=True)
class StepSeries:
    """What the run loop measures after every step (not only at sample times): time (s) and the fastest fluid
    particle's speed |u|max (m/s), so a window maximum misses no step."""

    t: np.ndarray
    max_speed: np.ndarray

    def window_max(self, start: float) -> float:
        """Largest |u|max (m/s) over the steps with t >= start (s); NaN when no step is in the window."""
        w = self.t >= start
        return float(self.max_speed[w].max()) if w.any() else float("nan")


class Sampler(Protocol):
    """Collects what a scene measures at sample times and turns it into metrics and time series.

    `fluid` is the mask of the particles still in the flow at that time (lost particles, kernel.escape, are
    excluded); `steps` holds the per-step measurements of the whole run."""

    def sample(self, t: float, pos: np.ndarray, vel: np.ndarray, p: np.ndarray, dirichlet: np.ndarray,
               fluid: np.ndarray) -> None: ...

    def finish(self, steps: StepSeries) -> tuple[dict[str, float], dict[str, np.ndarray]]: ...


@dataclass
class SceneSetup:
    """Initial particles (SI units) and the scene's reference scales.

    u_ref: reference speed for the Courant number and divergence check (m/s); length: reference length
    (m) used to make metrics non-dimensional; bbox_lo/hi: the box particles must stay in (m); walls: prescribed
    motion of wall/dummy particles (kernel.motion.RigidMotion, or BodyMotions for several bodies) or None for
    fixed walls; body_force(t, pos, vel, dt) -> (N, dim) extra acceleration (m/s^2) of the fluid, or None. A
    sampler may also offer `profiles()` -> dict of lists, stored in the record under `profiles` (e.g. a
    free-surface profile)."""

    pos: np.ndarray
    vel: np.ndarray
    ptype: np.ndarray
    p0: np.ndarray
    l0: float
    u_ref: float
    length: float
    bbox_lo: np.ndarray
    bbox_hi: np.ndarray
    end_time: float
    sample_interval: float
    sampler: Any
    info: dict
    walls: Any = None
    body_force: Callable | None = None
    nu: float | None = None
    """Kinematic viscosity (m^2/s) the scene imposes instead of fluid.nu (e.g. from a Reynolds number)."""
    gravity: np.ndarray | None = None
    """Gravity vector (m/s^2, dim components) the scene imposes; None = fluid.gravity along -z (the last axis)."""
    stop: Callable | None = None
    """stop(t) -> reason or None, asked after every sample: a reason ends the run early, as a result (status ok,
    info["stopped_early"]), e.g. once a seal's ingress is steady (scenes.ingress_metrics.SteadyStop)."""
    period: tuple = ()
    """Periodic box lengths (m) per axis, 0 = not periodic (the kernel's minimum image; y and z only): positions
    run unwrapped and are wrapped into [0, period) only for output (io.rundir)."""
    swirl: Any = None
    """kernel.motion.SwirlSurface of a 2.5D section's turning walls: the run then carries State.swirl (the
    circumferential velocity, written as the VTU field `swirl`) and gives the sampler `swirl=`; None = none."""
    snapshot_fields: dict | None = None
    """Constant per-particle fields written into every VTU snapshot ({name: (N,) or (N, dim) array}), e.g. where
    each fluid particle started; the run keeps the particles' order (a lost particle keeps its index)."""
