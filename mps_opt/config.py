"""Run configuration: frozen dataclass sections, validated once at the edge, addressed as `section.key`.

Sections: scene (per-scene parameters, registry in mps_opt.scenes), source (per-source-term parameters,
registry in mps_opt.kernel.source_terms), fluid, kernel, solver, run. `resolve(scene, overrides)` applies
`section.key=value` overrides, refuses unknown keys with the nearest valid one suggested, converts and range-
checks every value, and never imports numba (so bad input fails within a second, before any JIT compile)."""
from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from typing import Any, Mapping

from .budget import check_budget
from .kernel.params import ConfigError, Spec, nearest, param, spec_of, unknown_name, validate
from .kernel.source_terms import SOURCE_TERMS
from .methods import METHODS, method_overrides

SCHEMA_VERSION = 1
SOLVER_NAMES = ("auto", "pcg_ic0_2l", "pcg_ic0", "pcg_bic0", "pcg_ric0", "pcg_sgs", "pcg_jacobi", "scipy_cg",
                "scipy_direct")
"""Registered PPE solvers (mps_opt.kernel.solvers.SOLVERS; listed here so validation needs no numba)."""


RHEOLOGY_NAMES = ("newtonian", "bingham", "herschel_bulkley")
"""Registered rheologies (mps_opt.kernel.rheology.RHEOLOGIES; listed here so validation needs no numba)."""
VISCOUS_PRECONDITIONER_NAMES = ("ic0", "sgs", "jacobi")
"""Preconditioners of the implicit viscous solve (mps_opt.kernel.viscosity.VISCOUS_PRECONDITIONERS)."""


@dataclass(frozen=True)
class FluidConfig:
    """Fluid properties (SI). Default: water at 20 degC, Newtonian, explicit viscosity.

    Viscous oils (nu up to 10 m^2/s) and yield-stress fluids take viscosity_scheme = implicit (docs/viscosity.md):
    the explicit step is limited to dt <= run.viscous_number l0^2/nu, allowed but slow for large nu, and a
    non-Newtonian rheology needs the implicit step (refused otherwise)."""

    rho: float = param(1000.0, lo=0.0, hi=1e5, lo_open=True, unit="kg/m^3", doc="density")
    nu: float = param(1.0e-6, lo=0.0, hi=10.0, unit="m^2/s",
                      doc="kinematic viscosity (Newtonian), or the plastic viscosity mu_p/rho of bingham")
    gravity: float = param(9.81, lo=0.0, hi=1000.0, unit="m/s^2", doc="gravitational acceleration (along -z)")
    viscosity_scheme: str = param("explicit", choices=("explicit", "implicit"),
                                  doc="explicit: u + dt nu lap u (dt capped by run.viscous_number); implicit: "
                                      "backward Euler (I - dt L_nu) u* = u + dt g, no viscous dt limit "
                                      "(kernel.viscosity)")
    rheology: str = param("newtonian", choices=RHEOLOGY_NAMES,
                          doc="viscosity law (kernel.rheology); bingham and herschel_bulkley need the implicit scheme")
    yield_stress: float = param(0.0, lo=0.0, hi=1e6, unit="Pa", doc="yield stress tau_y of bingham/herschel_bulkley")
    regularisation: float = param(1000.0, lo=0.0, hi=1e8, lo_open=True, unit="s",
                                  doc="Papanastasiou (1987) regularisation m: stress tau_y (1 - exp(-m gamma_dot))")
    consistency: float = param(1e-3, lo=0.0, hi=1e6, lo_open=True, unit="Pa s^n",
                               doc="consistency K of herschel_bulkley (mu = K gamma_dot^(n-1) + yield part)")
    flow_index: float = param(1.0, lo=0.1, hi=2.0, doc="flow index n of herschel_bulkley (< 1 shear thinning)")
    shear_rate_floor: float = param(1e-3, lo=0.0, hi=1e3, lo_open=True, unit="1/s",
                                    doc="herschel_bulkley takes its power law at max(gamma_dot, this)")
    viscous_tolerance: float = param(1e-6, lo=0.0, hi=1e-2, lo_open=True,
                                     doc="implicit viscous CG: relative residual of the viscous increment")
    viscous_max_iterations: int = param(1000, lo=1, hi=1_000_000, doc="implicit viscous CG: iterations per component")
    viscous_preconditioner: str = param("ic0", choices=VISCOUS_PRECONDITIONER_NAMES,
                                        doc="preconditioner of the implicit viscous CG")

    def __post_init__(self):
        validate(self, "fluid")

    def check_combination(self) -> None:
        """The fields' joint constraint, judged once the scene's derived defaults are in (resolve): a scene file
        may supply viscosity_scheme = implicit for the yield-stress mud a user names."""
        if self.rheology != "newtonian" and self.viscosity_scheme != "implicit":
            raise ConfigError(f"fluid.rheology = {self.rheology!r} needs fluid.viscosity_scheme = 'implicit' (the "
                              "explicit step has one constant viscosity); allowed with 'explicit': newtonian")


@dataclass(frozen=True)
class KernelConfig:
    """Numerical model of the MPS kernel (radii in units of the particle spacing l0)."""

    re_number_density: float = param(2.1, lo=1.5, hi=5.0, doc="radius for number density and free surface")
    re_gradient: float = param(2.1, lo=1.5, hi=5.0, doc="radius of the pressure gradient")
    re_laplacian: float = param(3.1, lo=1.5, hi=5.0, doc="radius of the Laplacian (viscosity, PPE)")
    surface_threshold: float = param(0.97, lo=0.5, hi=1.0, lo_open=True, hi_open=True,
                                     doc="free-surface candidate when n* < threshold n0")
    surface_asymmetry: float = param(0.2, lo=0.0, hi=1.0,
                                     doc="candidate kept as surface only if its neighbourhood asymmetry exceeds this")
    collision_distance: float = param(0.5, lo=0.0, hi=1.0, hi_open=True,
                                      doc="collision model for pairs closer than this (x l0); 0 = off")
    restitution: float = param(0.2, lo=0.0, hi=1.0, doc="coefficient of restitution of the collision model")
    shifting: float = param(0.02, lo=0.0, hi=0.5, doc="particle-shifting coefficient (0 = off)")
    shifting_cap: float = param(0.2, lo=0.0, hi=1.0, lo_open=True, doc="largest shift per step (x l0)")
    gradient_correction: str = param("all", choices=("none", "surface", "all"),
                                     doc="where the moment-matrix gradient correction applies")
    pressure_gradient: str = param("mps", choices=("mps", "cmps", "cmps_local_min"),
                                   doc="mps: (p_j - p^_i) form; cmps: Khayyer-Gotoh antisymmetric (p_i + p_j) "
                                       "form, floor 0; cmps_local_min: floor p^_i + p^_j as published "
                                       "(kernel.timestep.PRESSURE_GRADIENTS)")
    consistent_ppe: bool = param(True, choices=(True, False),
                                 doc="scale the PPE Laplacian by the lattice projection gain (docs/kernel.md)")
    surface_correction: str = param("gradient", choices=("gradient", "extrapolate"),
                                    doc="free-surface particles: own pressure gradient, or the mean correction of "
                                        "the inner fluid beneath")
    near_surface_tension: bool = param(True, choices=(True, False),
                                       doc="keep negative PPE sources next to the free surface (False: set them "
                                           "to 0; measured worse, docs/kernel.md)")
    skin: float = param(0.5, lo=0.1, hi=2.0, doc="Verlet-list skin (x l0)")


@dataclass(frozen=True)
class SolverConfig:
    """PPE solver: relative tolerance ||b - Ax|| <= tolerance ||b||.

    Default name `auto`: IC(0)-PCG in 2D, Jacobi-PCG in 3D (kernel.solver_choice, measured there); tolerance
    unset = the chosen solver's calibrated tolerance (1e-6 for pcg_ic0, 1e-7 for pcg_jacobi, pcg_ric0 and
    pcg_ic0_2l). For pcg_ic0, 1e-6 is the loosest tolerance at which no still-water metric moves when it is
    tightened to 1e-8
    (benchmarks/ppe_tolerance.py, replicated runs; docs/kernel.md). At 1e-5 standard MPS's probe-pressure
    noise at d/h = 0.025 reads 30 % low (1.66 against 2.31-2.38 % of rho g h). The two-level pcg_ic0_2l needs
    ~20 % fewer iterations at 1e-6 but does not meet the same check there (its probe std still reads low at
    1e-6 and converges at 1e-7), where it is no faster than pcg_ic0 at 1e-6 (docs/kernel.md). pcg_ric0 (relaxed
    modified IC) is the same story: it passes the check at 1e-7, where it is 5-12 % faster than pcg_ic0 at 1e-6
    in 2D and slower in 3D; the tolerance is tied to the solver, so a solver change needs the check re-run."""

    name: str = param("auto", choices=SOLVER_NAMES, doc="PPE solver (auto: pcg_ic0 in 2D, pcg_jacobi in 3D)")
    tolerance: float | None = param(None, lo=0.0, hi=1e-2, lo_open=True, optional=True,
                                    doc="relative residual (unset: the solver's calibrated tolerance, "
                                        "kernel.solver_choice)")
    aggregate_size: float = param(6.0, lo=2.0, hi=100.0,
                                  doc="edge of the coarse aggregates of pcg_ic0_2l (x l0)")
    max_aggregates: int = param(400, lo=0, hi=100000,
                                doc="at most this many coarse aggregates (edge enlarged as needed; 0 = no limit)")
    max_iterations: int = param(2000, lo=1, hi=1_000_000, doc="iteration cap; reaching it = diverged")
    unanchored_boost: float = param(0.01, lo=0.0, hi=10.0, lo_open=True,
                                    doc="diagonal raise for clusters with no Dirichlet particle")


@dataclass(frozen=True)
class RunConfig:
    """Time stepping, stopping, output. Times in s; None = the scene's documented default."""

    end_time: float | None = param(None, lo=0.0, hi=1e4, lo_open=True, unit="s", optional=True)
    dt: float | None = param(None, lo=0.0, hi=1.0, lo_open=True, unit="s", optional=True,
                             doc="fixed time step instead of the Courant rule")
    courant: float = param(0.2, lo=0.0, hi=2.0, lo_open=True, doc="C = dt max(|u|max, U_ref)/l0")
    viscous_number: float = param(0.2, lo=0.0, hi=1.0, lo_open=True, doc="dt <= this * l0^2/nu")
    max_speed_factor: float = param(10.0, lo=1.0, hi=1e4, doc="diverged when |u|max > this * U_ref")
    bbox_margin: float = param(0.5, lo=0.0, hi=100.0,
                               doc="a fluid particle farther than this x size outside the scene box, sideways or below, is lost")
    max_lost_fraction: float = param(0.005, lo=0.0, hi=1.0,
                                     doc="diverged once more than this share of the fluid particles is lost")
    sample_interval: float | None = param(None, lo=0.0, hi=1e3, lo_open=True, unit="s", optional=True,
                                          doc="metric sampling interval")
    snapshot_interval: float | None = param(None, lo=0.0, hi=1e3, lo_open=True, unit="s", optional=True,
                                            doc="VTU snapshot interval with --out")
    seed: int | None = param(None, lo=0, hi=2**31 - 1, optional=True,
                             doc="independent realisation: fluid particles start jittered by run.jitter x l0 with "
                                 "this random seed (None = the perfect lattice); the same seed is bit-identical")
    jitter: float = param(0.01, lo=0.0, hi=0.2, hi_open=True,
                          doc="largest initial displacement per coordinate of a fluid particle (x l0) when run.seed is set")
    threads: int = param(1, lo=1, hi=1024, doc="numba threads (more than numba's NUMBA_NUM_THREADS run on those)")
    max_particles: int = param(2_000_000, lo=1, hi=10**10,
                               doc="refuse a run whose scene would build more particles "
                                   "(estimate and memory: mps_opt.budget)")


SECTIONS = {"fluid": FluidConfig, "kernel": KernelConfig, "solver": SolverConfig, "run": RunConfig}


@dataclass(frozen=True)
class Config:
    """A fully resolved run: scene and source carry their registry name."""

    scene_name: str
    scene: Any
    source_name: str
    source: Any
    fluid: FluidConfig = field(default_factory=FluidConfig)
    kernel: KernelConfig = field(default_factory=KernelConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    run: RunConfig = field(default_factory=RunConfig)
    method_name: str | None = None
    """The named method (mps_opt.methods) the source and its kernel switches came from, if any."""

    def to_dict(self) -> dict:
        """Nested plain dict, keyed exactly like the `--set` keys (plus scene.name, source.name, method.name)."""
        out = {"scene": {"name": self.scene_name, **dataclasses.asdict(self.scene)},
               "source": {"name": self.source_name, **dataclasses.asdict(self.source)}}
        for name in SECTIONS:
            out[name] = dataclasses.asdict(getattr(self, name))
        if self.method_name is not None:
            out["method"] = {"name": self.method_name}
        return out


def _is_int(ftype) -> bool:
    """An int field, optional or not (annotations are strings here: `from __future__ import annotations`)."""
    return ftype is int or str(ftype).replace(" ", "") in ("int", "int|None")


def _convert(raw: Any, spec, key: str, ftype) -> Any:
    """Parse a CLI string (or pass a TOML value) to the field's type; a clear error otherwise."""
    if not isinstance(raw, str):
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            return raw
        if _is_int(ftype) and float(raw).is_integer():
            return int(raw)
        if "float" in str(ftype) and isinstance(raw, int):
            return float(raw)  # 1 and 1.0 must resolve (and hash) alike
        return raw
    text = raw.strip()
    if spec.optional and text.lower() in ("none", "default", ""):
        return None
    if spec.choices is not None and all(isinstance(c, bool) for c in spec.choices):
        low = text.lower()
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise ConfigError(f"{key} = {raw!r}: not a boolean; allowed {spec.describe()}")
    if spec.choices is not None:
        if all(isinstance(c, int) and not isinstance(c, bool) for c in spec.choices):
            try:
                return int(text)
            except ValueError:
                raise ConfigError(f"{key} = {raw!r}: not one of the allowed values; allowed {spec.describe()}") from None
        return text
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{key} = {raw!r}: not a number; allowed {spec.describe()}") from None
    if _is_int(ftype):
        if not value.is_integer():
            raise ConfigError(f"{key} = {raw!r}: not a whole number; allowed {spec.describe()}")
        return int(value)
    return value


def _suggest(key: str, valid: list[str]) -> str:
    near = nearest(key, valid)
    return f"; did you mean '{near}'?" if near else f"; valid keys start with: {', '.join(sorted({v.split('.')[0] for v in valid}))}"


def _section_values(cls, values: Mapping[str, Any], section: str, label: str):
    """Build and validate dataclass `cls` from {field: raw value}; unknown fields refused."""
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs = {}
    for k, raw in values.items():
        if k not in names:
            valid = [f"{section}.{n}" for n in names]
            raise ConfigError(f"{section}.{k}: not a parameter of {label}{_suggest(f'{section}.{k}', valid)}")
        f = next(f for f in dataclasses.fields(cls) if f.name == k)
        kwargs[k] = _convert(raw, spec_of(cls, k), f"{section}.{k}", f.type)
    obj = cls(**kwargs)
    validate(obj, section)
    return obj


def all_keys(scene_cls=None) -> list[str]:
    """Every valid `section.key` (scene keys of one scene, or of every registered scene)."""
    from .scenes import SCENES

    keys = ["scene.name", "source.name"]
    scenes = [scene_cls] if scene_cls is not None else [s.Params for s in SCENES.values()]
    for cls in scenes:
        keys += [f"scene.{f.name}" for f in dataclasses.fields(cls)]
    for cls in SOURCE_TERMS.values():
        keys += [f"source.{f.name}" for f in dataclasses.fields(cls)]
    for name, cls in SECTIONS.items():
        keys += [f"{name}.{f.name}" for f in dataclasses.fields(cls)]
    return sorted(set(keys))


def _derived_defaults(cfg: Config, scene, explicit: set[str]) -> Config:
    """Apply the defaults a scene derives from the resolved config (`scene.derived_defaults(cfg)` -> {key: value}),
    e.g. a viscosity that keeps a Reynolds number; a key the user gave explicitly always wins."""
    derive = getattr(scene, "derived_defaults", None)
    if derive is None:
        return cfg
    for key, value in derive(cfg).items():
        if key in explicit:
            continue
        section, _, name = key.partition(".")
        obj = dataclasses.replace(getattr(cfg, section), **{name: value})
        validate(obj, section)
        cfg = dataclasses.replace(cfg, **{section: obj})
    return cfg


def resolve(scene: str, overrides: Mapping[str, Any] | None = None, source: str | None = None) -> Config:
    """Config for `scene` with `section.key -> value` overrides; raises ConfigError naming the bad key.

    Source selection: `source.name` (or `source`) if given; else kondo_koshizuka (with beta = gamma = 1
    unless source.beta/source.gamma are given)."""
    from .scenes import SCENES

    overrides = dict(overrides or {})
    scene = overrides.pop("scene.name", scene)
    if scene not in SCENES:
        raise ConfigError(unknown_name("scene", scene, SCENES, "scene"))
    method = overrides.pop("method.name", None)
    method_values: dict[str, Any] = {}
    if method is not None:
        if method not in METHODS:
            raise ConfigError(unknown_name("method.name", method, METHODS, "method"))
        method_values = method_overrides(method)
        chosen = overrides.get("source.name", source)
        if chosen is not None and chosen != method_values["source.name"]:
            raise ConfigError(f"source.name = {chosen!r} contradicts method {method!r} (source "
                              f"{method_values['source.name']!r}); give one of them")
        source = method_values.pop("source.name")
    src_name = overrides.pop("source.name", source) or SCENES[scene].defaults.get("source.name") or "kondo_koshizuka"
    if src_name not in SOURCE_TERMS:
        raise ConfigError(unknown_name("source.name", src_name, SOURCE_TERMS, "source term"))
    defaults = {k: v for k, v in SCENES[scene].defaults.items() if k != "source.name" and (
                not k.startswith("source.") or k.partition(".")[2] in SOURCE_TERMS[src_name].__dataclass_fields__)}
    explicit = set(overrides)
    overrides = {**defaults, **method_values, **overrides}
    scene_cls = SCENES[scene].Params
    grouped: dict[str, dict[str, Any]] = {s: {} for s in ("scene", "source", *SECTIONS)}
    valid = all_keys(scene_cls)
    for key, raw in overrides.items():
        section, _, name = key.partition(".")
        if section not in grouped or not name:
            raise ConfigError(f"{key}: unknown key{_suggest(key, valid)}")
        grouped[section][name] = raw
    scene_obj = _section_values(scene_cls, grouped["scene"], "scene", f"scene '{scene}'")
    source_obj = _section_values(SOURCE_TERMS[src_name], grouped["source"], "source", f"source term '{src_name}'")
    sections = {name: _section_values(cls, grouped[name], name, f"section '{name}'") for name, cls in SECTIONS.items()}
    cfg = Config(scene_name=scene, scene=scene_obj, source_name=src_name, source=source_obj, **sections,
                 method_name=method)
    cfg = _derived_defaults(cfg, SCENES[scene], explicit | set(method_values))
    cfg.fluid.check_combination()
    SCENES[scene].check(cfg)
    check_budget(cfg)
    if cfg.run.end_time is None:
        cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, end_time=SCENES[scene].end_time(cfg)))
    return cfg


def from_dict(d: Mapping[str, Any]) -> Config:
    """Config from a nested dict as written by Config.to_dict (e.g. a record's `config`)."""
    flat = {}
    for section, values in d.items():
        for k, v in values.items():
            if (section, k) in (("scene", "name"), ("source", "name")):
                continue
            flat[f"{section}.{k}"] = v
    return resolve(d["scene"]["name"], flat, source=d["source"]["name"])


def parse_set(items: list[str], flag: str = "--set") -> dict[str, Any]:
    """``section.key=value`` strings to overrides; values are TOML literals when they parse as one (``1e-9``,
    ``true``, ``[1, 2]``), else the raw text. ConfigError naming the item unless it has a section and a key."""
    out: dict[str, Any] = {}
    for item in items:
        key, eq, raw = item.partition("=")
        key = key.strip()
        section, dot, name = key.partition(".")
        if not eq or not dot or not section or not name:
            raise ConfigError(f"{flag} {item!r}: expected section.key=value")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        out[key] = value
    return out


@dataclass(frozen=True)
class FieldInfo:
    """One numeric config field of a resolved scene + source: its key, allowed values, unit and value there."""

    key: str
    spec: Spec
    type: str
    value: Any

    @property
    def is_float(self) -> bool:
        """True for float fields (optional ones included), the only kind a study may vary continuously."""
        return self.type.replace(" ", "") in ("float", "float|None", "Optional[float]")


def field_info(scene: str, key: str, overrides: Mapping[str, Any] | None = None) -> FieldInfo:
    """The declared field behind ``key`` (e.g. ``source.relaxation``) for ``scene`` with ``overrides`` (which pick
    the source term): ConfigError naming the key (nearest valid key suggested) if the config has no such field.
    ``value`` is the field's value in the resolved config (the scene's default unless ``overrides`` set it)."""
    from .scenes import SCENES

    cfg = resolve(scene, overrides)
    section, _, name = key.partition(".")
    classes = {"scene": type(cfg.scene), "source": type(cfg.source), **SECTIONS}
    labels = {"scene": f"scene '{cfg.scene_name}'", "source": f"source term '{cfg.source_name}'"}
    cls = classes.get(section)
    names = [f.name for f in dataclasses.fields(cls)] if cls is not None else []
    if cls is None:
        raise ConfigError(f"{key}: unknown key{_suggest(key, all_keys(SCENES[cfg.scene_name].Params))}")
    if name not in names:
        hint = _suggest(key, [f"{section}.{n}" for n in names])
        if section == "source":
            owners = sorted(n for n, c in SOURCE_TERMS.items() if name in c.__dataclass_fields__)
            if owners:
                terms = "source term" + ("s " if len(owners) > 1 else " ") + ", ".join(f"'{o}'" for o in owners)
                hint = f" (a parameter of {terms}: set source.name)"
        raise ConfigError(f"{key}: not a parameter of {labels.get(section, f'section {section!r}')}{hint}")
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    obj = getattr(cfg, section)
    return FieldInfo(key, f.metadata.get("spec", Spec()), str(f.type), getattr(obj, name))
