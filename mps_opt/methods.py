"""Named methods: a PPE source term, its parameters and the kernel switches that belong to it, in a registry.

A comparison "method A against method B" is only meaningful when each side states every switch it depends on.
The one that matters most is ``kernel.consistent_ppe`` (the PPE Laplacian scaled by the lattice projection gain
g0, docs/kernel.md): for a density source it is exactly a fixed relaxation 1/g0 of the source (g0 = 1.4175 in
2D, 1.0731 in 3D at re = 2.1 l0), so it changes what "standard MPS" and Kondo-Koshizuka's (beta, gamma) mean
(the coefficient on n* is no longer 1). Every method here therefore sets it explicitly.

Chosen by ``python -m mps_opt.run SCENE --method NAME``, ``--set method.name=NAME`` or ``method = "NAME"`` in a
study; the method's values sit between the scene's defaults and explicit ``--set`` keys (which still win), and
the resolved config and the record carry ``method.name``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

__all__ = ["Method", "METHODS", "register_method", "method_overrides"]


@dataclass(frozen=True)
class Method:
    """One named method: ``source`` (SOURCE_TERMS name) and ``values`` (``--set`` keys: source.*, kernel.*)."""

    name: str
    source: str
    values: Mapping[str, Any]
    doc: str
    reference: str
    role: str = "baseline"
    """baseline (what public codes or papers ship), project (this project's default), tuned (an optimum)."""
    notes: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        bad = [k for k in self.values if not (k.startswith("source.") or k.startswith("kernel."))]
        if bad:
            raise ValueError(f"method {self.name}: only source.* and kernel.* keys belong to a method, got {bad}")
        if "kernel.consistent_ppe" not in self.values:
            raise ValueError(f"method {self.name}: must state kernel.consistent_ppe (it changes the method)")


_METHODS: dict[str, Method] = {}
METHODS: Mapping[str, Method] = MappingProxyType(_METHODS)
"""Registry name -> Method (read-only; add one with ``register_method``)."""


def register_method(method: Method) -> Method:
    if method.name in _METHODS:
        raise ValueError(f"method {method.name!r} registered twice")
    _METHODS[method.name] = method
    return method


def method_overrides(name: str) -> dict[str, Any]:
    """The ``--set`` overrides of method ``name`` (source.name included); KeyError if unknown."""
    m = METHODS[name]
    return {"source.name": m.source, **m.values}


_TEXTBOOK = ("Koshizuka, Shibata, Kondo & Matsunaga, Moving Particle Semi-implicit Method, Academic Press 2018 "
             "(ISBN 9780128127797), sample code mps.c: RELAXATION_COEFFICIENT_FOR_PRESSURE 0.2, COMPRESSIBILITY "
             "0.45E-9, radii 2.1/2.1/3.1 l0, surface threshold 0.97; MPS-Basic (github.com/MPS-Basic/MPS-Basic) "
             "input/hydrostatic/settings.yml: relaxationCoefficientForPressure 0.2, compressibility 0.45e-09 "
             "(it takes the number density at 3.1 l0, not 2.1)")

register_method(Method(
    "standard_textbook", "standard",
    {"source.relaxation": 1.0, "source.compressibility": 0.0, "kernel.consistent_ppe": False},
    "Standard MPS as first published: source (n* - n0)/n0 / dt^2, no relaxation, no compressibility, no gain. "
    "Linearly unstable in 2D from a perfect lattice (g0 > 4/3, docs/kernel.md): expect `diverged`.",
    "Koshizuka & Oka (1996), Nucl. Sci. Eng. 123:421"))
register_method(Method(
    "standard_public", "standard",
    {"source.relaxation": 0.2, "source.compressibility": 0.45e-9, "kernel.consistent_ppe": False},
    "Standard MPS as the public codes ship it: relaxation 0.2 on the source, artificial compressibility "
    "0.45e-9 1/Pa on the diagonal, no projection gain.",
    _TEXTBOOK))
register_method(Method(
    "standard_consistent", "standard",
    {"source.relaxation": 1.0, "source.compressibility": 0.0, "kernel.consistent_ppe": True},
    "This project's former default 'standard MPS': relaxation 1 with the projection gain, which equals "
    "relaxation 1/g0 without it (0.7055 in 2D, 0.932 in 3D).",
    "Koshizuka & Oka (1996); gain: docs/kernel.md", role="project"))
register_method(Method(
    "kk_report", "kondo_koshizuka",
    {"source.beta": 0.64, "source.gamma": 0.15, "kernel.consistent_ppe": True},
    "Kondo-Koshizuka source at the source report's optimum (beta 0.64, gamma 0.15), with the projection gain "
    "as every study of this project has run it.",
    "Kondo & Koshizuka (2011), IJNMF 65:638; the source report (seed section 3)", role="project"))
register_method(Method(
    "kk_report_nogain", "kondo_koshizuka",
    {"source.beta": 0.64, "source.gamma": 0.15, "kernel.consistent_ppe": False},
    "Kondo-Koshizuka source at the report's (0.64, 0.15) as the formula reads (no projection gain).",
    "Kondo & Koshizuka (2011), IJNMF 65:638; the source report (seed section 3)"))
register_method(Method(
    "tanaka_masunaga", "tanaka_masunaga",
    {"source.gamma": 0.05, "kernel.consistent_ppe": False},
    "Tanaka-Masunaga mixed source at the published gamma 0.05. Divergence-driven, so no projection gain (the "
    "rule of kernel/source_terms.py; before mps-kernel-4 it wrongly got the gain).",
    "Tanaka & Masunaga (2010), J. Comput. Phys. 229:4279"))
register_method(Method(
    "khayyer_gotoh_ecs", "khayyer_gotoh_ecs",
    {"source.gamma": 0.0, "kernel.consistent_ppe": False},
    "Higher-order source with the error-compensating terms, as published (gamma 0). Divergence-based: no gain.",
    "Khayyer & Gotoh (2011), J. Comput. Phys. 230:3093"))

# Each stabiliser at the optimum of its own tuning study (studies/tune-*.toml, measured 2026-12-16: 2D still water
# h = 0.1 m, d/h 0.025 and 0.015, 1.0 s, scrambled Sobol' design, score = detrended probe std, the report's
# thresholds; values to 3 significant figures). Each optimum is a point in a region that the data cannot split
# (the study's 95 % credible set of the best point, in its report); studies/methods-tuned.toml replicates them.
_TUNED = "this project's tuning study studies/{}.toml (2026-12-16); 95 % region of the best point: {}"
_TUNED_OPTIMA = (  # name, source, values, what it is, tuning study, its 95 % region
    ("standard_tuned", "standard",
     {"source.relaxation": 0.183, "source.compressibility": 1.0e-9, "kernel.re_laplacian": 2.87,
      "kernel.consistent_ppe": False},
     "Standard MPS tuned over relaxation x compressibility x Laplacian radius: close to the public codes' "
     "relaxation 0.2 / 0.45e-9 1/Pa.",
     "tune-standard", "28 % of the domain; compressibility 1e-11-1e-8 1/Pa makes no measurable difference"),
    ("kk_nogain_tuned", "kondo_koshizuka",
     {"source.beta": 0.81, "source.gamma": 0.588, "kernel.re_laplacian": 2.1, "kernel.consistent_ppe": False},
     "Kondo-Koshizuka as published (no projection gain) tuned over beta x gamma x Laplacian radius.",
     "tune-kk-nogain", "8 % of the domain"),
    ("kk_gain_tuned", "kondo_koshizuka",
     {"source.beta": 0.588, "source.gamma": 0.177, "kernel.re_laplacian": 2.83, "kernel.consistent_ppe": True},
     "Kondo-Koshizuka with the projection gain tuned over beta x gamma x Laplacian radius: next to the "
     "report's (0.64, 0.15).",
     "tune-kk-gain", "20 % of the domain"),
    ("tanaka_masunaga_tuned", "tanaka_masunaga",
     {"source.gamma": 0.108, "kernel.re_laplacian": 3.09, "kernel.consistent_ppe": False},
     "Tanaka-Masunaga tuned over gamma x Laplacian radius.",
     "tune-tanaka-masunaga", "gamma <= 0.15 at any radius, 16 % of the domain"),
    ("hs_tuned", "khayyer_gotoh_hs",
     {"source.gamma": 0.09, "kernel.re_laplacian": 2.42, "kernel.consistent_ppe": False},
     "Khayyer-Gotoh higher-order source with the density-error term, tuned over gamma x Laplacian radius.",
     "tune-hs", "gamma 0.064-0.5, 13 % of the domain"),
    ("ecs_tuned", "khayyer_gotoh_ecs",
     {"source.gamma": 0.035, "kernel.re_laplacian": 2.13, "kernel.consistent_ppe": False},
     "Khayyer-Gotoh ECS tuned over gamma x Laplacian radius.",
     "tune-ecs", "7 % of the domain"),
)
for _name, _source, _values, _doc, _study, _region in _TUNED_OPTIMA:
    register_method(Method(_name, _source, _values, _doc, _TUNED.format(_study, _region), role="tuned"))
