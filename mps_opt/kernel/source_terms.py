"""PPE source terms, in a registry: each entry is a frozen dataclass of its parameters with `rhs`.

All return b of A p = b with A = -lap/rho (so b has units 1/s^2; Koshizuka & Oka 1996 sign convention
flipped). History densities: n_k is the number density at the corrected positions r^k of the previous step
(computed at the start of this step) and n_km1 the one before; on the first step both equal the initial
field. We use the corrected-position density, not the previous step's n*, because only then does the exact-
PPE density error follow the damped recursion e^{k+1} = (2-beta-gamma) e^k - (1-beta) e^{k-1} (stable and
over-damped at the report's beta = 0.64, gamma = 0.15); with n* in its place the linearised model has a root
of modulus > 1 there (mps-notes.md; checked in tests/test_source_terms.py).

`density_based` sources (a density error drives the PPE) get the PPE Laplacian scaled by the lattice
projection gain (kernel.consistent_ppe, docs/kernel.md); the divergence-based Tanaka-Masunaga, HS and ECS do
not: for HS/ECS the renormalised divergence of the correction velocity already equals the lambda-Laplacian of
p, and Tanaka-Masunaga's <div u*> term is a divergence too (its small gamma term is a correction)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .params import param


@dataclass(frozen=True)
class SourceInputs:
    """What a source term may use: densities (dimensionless), n0, dt (s), <div u*> (1/s) if requested."""

    n_star: np.ndarray
    n_k: np.ndarray
    n_km1: np.ndarray
    n0: float
    dt: float
    div_u_star: np.ndarray | None = None
    div_hs_star: np.ndarray | None = None
    """Higher-order (Khayyer-Gotoh) divergence of u* at r* (1/s), if the source asks for it."""
    div_hs_k: np.ndarray | None = None
    """Higher-order divergence of u^k at r^k (1/s), if the source asks for it."""


SOURCE_TERMS: dict[str, type] = {}
"""Registry name -> source-term dataclass."""


class SourceTerm:
    """Defaults every registered source term inherits: it needs n*, n^k, n^{k-1} only, is density based (the PPE
    carries the projection gain) and adds nothing to the diagonal."""

    needs_divergence: ClassVar[bool] = False
    needs_hs: ClassVar[tuple] = ()
    density_based: ClassVar[bool] = True

    def diagonal(self, dt: float) -> float:
        return 0.0


def register_source(name: str):
    """Class decorator adding a source term to SOURCE_TERMS under `name`."""

    def deco(cls):
        cls.name = name
        SOURCE_TERMS[name] = cls
        return cls

    return deco


@register_source("standard")
@dataclass(frozen=True)
class Standard(SourceTerm):
    """Standard MPS: -(rho/dt^2) relaxation (n* - n0)/n0, optional compressibility alpha on the diagonal
    (Koshizuka & Oka 1996; relaxation and compressibility as in MPS-Basic / Ikeda et al. 2001)."""

    relaxation: float = param(1.0, lo=0.0, hi=1.0, lo_open=True, doc="relaxation coefficient of the density error")
    compressibility: float = param(0.0, lo=0.0, hi=1e-6, unit="1/Pa", doc="artificial compressibility alpha")

    def rhs(self, s: SourceInputs) -> np.ndarray:
        return self.relaxation * (s.n_star - s.n0) / (s.n0 * s.dt**2)

    def diagonal(self, dt: float) -> float:
        return self.compressibility / dt**2


@register_source("kondo_koshizuka")
@dataclass(frozen=True)
class KondoKoshizuka(SourceTerm):
    """Kondo & Koshizuka (2011, IJNMF 65:638) source, the corrected seed eq. 2:
    -(rho/dt^2)[(1-beta)(n*-2n^k+n^{k-1}) + (beta-gamma)(n*-n^k) + gamma(n*-n0)]/n0; beta = gamma = 1 is
    standard MPS."""

    beta: float = param(1.0, lo=0.0, hi=1.0, lo_open=True, doc="damping of the density-change rate")
    gamma: float = param(1.0, lo=0.0, hi=1.0, lo_open=True, doc="relaxation of the accumulated density error")

    def rhs(self, s: SourceInputs) -> np.ndarray:
        b, g = self.beta, self.gamma
        bracket = ((1.0 - b) * (s.n_star - 2.0 * s.n_k + s.n_km1) + (b - g) * (s.n_star - s.n_k)
                   + g * (s.n_star - s.n0))
        return bracket / (s.n0 * s.dt**2)


@register_source("tanaka_masunaga")
@dataclass(frozen=True)
class TanakaMasunaga(SourceTerm):
    """Tanaka & Masunaga (2010, J. Comput. Phys. 229:4279) mixed source:
    (rho/dt) <div u*> - gamma (rho/dt^2) (n^k - n0)/n0."""

    gamma: float = param(0.05, lo=0.0, hi=1.0, lo_open=True, doc="weight of the density-error term")
    needs_divergence: ClassVar[bool] = True
    density_based: ClassVar[bool] = False  # driven by <div u*>, like HS: no projection gain (mps-kernel-4;
    # before, it got the gain against the rule above)

    def rhs(self, s: SourceInputs) -> np.ndarray:
        return -s.div_u_star / s.dt + self.gamma * (s.n_k - s.n0) / (s.n0 * s.dt**2)


@register_source("khayyer_gotoh_hs")
@dataclass(frozen=True)
class KhayyerGotohHS(SourceTerm):
    """Khayyer & Gotoh (2009, Coastal Eng. 56:419) higher-order source: the PPE source from the analytic
    number-density rate of u* at r*, renormalised with the lattice sum so it is the divergence of u*
    (kernel.higher_order.hs_divergence): b = -<div u*>_HS / dt + gamma (n^k - n0)/(n0 dt^2). gamma = 0 is
    the pure HS; a divergence source alone lets the density drift (measured: docs/methods.md)."""

    gamma: float = param(0.05, lo=0.0, hi=1.0, doc="weight of the density-error term (0 = pure HS, which drifts)")
    needs_hs: ClassVar[tuple] = ("star",)
    density_based: ClassVar[bool] = False

    def rhs(self, s: SourceInputs) -> np.ndarray:
        from .higher_order import hs_source  # numba module: imported at run time, not at config validation

        return hs_source(s.div_hs_star, s.dt) + self.gamma * (s.n_k - s.n0) / (s.n0 * s.dt**2)


@register_source("khayyer_gotoh_ecs")
@dataclass(frozen=True)
class KhayyerGotohECS(SourceTerm):
    """HS plus the error-compensating source of Khayyer & Gotoh (2011, J. Comput. Phys. 230:3093):
    b = -<div u*>_HS/dt + |eps| (-<div u^k>_HS)/dt + |dt <div u^k>_HS| eps/dt^2 with eps = (n^k - n0)/n0
    (kernel.higher_order.ecs_source). The added terms push a growing density error back; they vanish when
    the error already shrinks. gamma adds gamma (n^k - n0)/(n0 dt^2) as for HS (0 = as published)."""

    gamma: float = param(0.05, lo=0.0, hi=1.0, doc="weight of an extra density-error term (0 = as published, drifts)")
    needs_hs: ClassVar[tuple] = ("star", "k")
    density_based: ClassVar[bool] = False

    def rhs(self, s: SourceInputs) -> np.ndarray:
        from .higher_order import ecs_source

        return (ecs_source(s.div_hs_star, s.div_hs_k, s.n_k, s.n0, s.dt)
                + self.gamma * (s.n_k - s.n0) / (s.n0 * s.dt**2))


def source_parameter_names() -> set[str]:
    """Every parameter name any registered source term takes (for --set key suggestions)."""
    import dataclasses

    return {f.name for cls in SOURCE_TERMS.values() for f in dataclasses.fields(cls)}
