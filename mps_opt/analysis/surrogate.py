"""Kriging (Gaussian-process) response surfaces of MPS still-water objectives over 1-4 named inputs.

One surface is fitted per objective and particle resolution, following the response-surface
methodology of the beta-gamma study: GP regression with a Matern-5/2 anisotropic kernel plus a
white-noise term (Rasmussen & Williams 2006, ch. 2 and 4), closed-form leave-one-out validation
(R&W 2006, sec. 5.4.2, eq. 5.12) and a GP classifier for the probability that a run stays stable.
Inputs are given in their own units and mapped to the unit cube by an ``InputSpace`` (mps_opt.space)
before the GP sees them; without one, X must already live on [0, 1]^d (the (beta, gamma) case).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import cho_factor, cho_solve
from sklearn.gaussian_process import GaussianProcessClassifier, GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Kernel, Matern, WhiteKernel

from mps_opt.space import InputSpace, default_names

INPUT_NAMES: tuple[str, str] = ("beta", "gamma")
"""Default names of two inputs (the original (beta, gamma) study), in column order of X."""

LENGTH_SCALE_BOUNDS: tuple[float, float] = (1e-2, 1e1)
"""Length-scale bounds in unit-cube units (each input's domain maps to [0, 1])."""

CONSTANT_BOUNDS: tuple[float, float] = (1e-3, 1e3)
"""Signal-variance bounds in normalized-y units (variance 1 = data variance)."""

NOISE_BOUNDS: tuple[float, float] = (1e-6, 1e0)
"""White-noise variance bounds in normalized-y units; the floor keeps K well conditioned."""

BOUND_RTOL: float = 0.01
"""A hyperparameter 'hits' a bound when within this fraction of its log-bounds width."""

DivergedPolicy = Literal["clip", "mask"]


@dataclass(frozen=True)
class SurfaceSpec:
    """How to fit one objective: log transform, clip value for diverged/huge runs, and policy.

    `clip` is in objective units and acts as an upper cap; `diverged_policy="clip"` replaces
    diverged runs by it, `"mask"` drops them from the fit.
    """

    objective: str
    log: bool = False
    clip: float | None = None
    diverged_policy: DivergedPolicy = "clip"

    def __post_init__(self) -> None:
        if self.diverged_policy not in ("clip", "mask"):
            raise ValueError(
                f"{self.objective}: diverged_policy must be 'clip' or 'mask', "
                f"got {self.diverged_policy!r}"
            )
        if self.clip is not None and not np.isfinite(self.clip):
            raise ValueError(f"{self.objective}: clip must be finite, got {self.clip!r}")
        if self.log and self.clip is not None and self.clip <= 0:
            raise ValueError(f"{self.objective}: clip must be > 0 for a log surface")

    def to_latent(self, y: ArrayLike) -> NDArray[np.float64]:
        """Map objective values to the fitted space (log if `log`; y <= 0 maps to -inf)."""
        y = np.asarray(y, dtype=float)
        if not self.log:
            return y
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(y > 0, np.log(np.where(y > 0, y, 1.0)), -np.inf)

    def from_latent(self, z: ArrayLike) -> NDArray[np.float64]:
        """Map fitted-space values back to objective units (exp if `log`)."""
        z = np.asarray(z, dtype=float)
        if not self.log:
            return z
        with np.errstate(over="ignore"):
            return np.exp(z)


@dataclass(frozen=True)
class LooResult:
    """Closed-form leave-one-out residuals (y_i - mu_{-i}) and variances at the fitted points."""

    residual: NDArray[np.float64]
    """Residuals in the fitted (latent) space."""
    variance: NDArray[np.float64]
    """LOO predictive variances in the fitted space (include the white-noise term)."""
    residual_objective: NDArray[np.float64]
    """Residuals in objective units: to_objective(y_i) - to_objective(mu_{-i})."""
    y_fit: NDArray[np.float64]
    """Fitted-space targets the residuals refer to."""


@dataclass(frozen=True, eq=False)
class Surface:
    """A fitted Kriging surface for one objective; keeps raw data next to the fitted targets."""

    spec: SurfaceSpec
    gp: GaussianProcessRegressor
    X_raw: NDArray[np.float64]
    """All inputs passed to `fit_surface` (input units), shape (n, d)."""
    y_raw: NDArray[np.float64]
    """All raw objective values (NaN/inf/huge kept as given), shape (n,)."""
    diverged: NDArray[np.bool_]
    """Runs treated as diverged (flagged or non-finite), shape (n,)."""
    used: NDArray[np.bool_]
    """Runs that entered the fit, shape (n,)."""
    X_fit: NDArray[np.float64]
    """Inputs of the used runs in unit-cube coordinates (what the GP saw), shape (n_used, d)."""
    y_fit: NDArray[np.float64]
    """Fitted-space targets (after clipping and log), shape (n_used,)."""
    y_mean: float
    """Mean used to normalize y_fit (normalize_y=True), fitted space."""
    y_scale: float
    """Standard deviation used to normalize y_fit, fitted space."""
    space: InputSpace = field(default_factory=lambda: InputSpace.unit(INPUT_NAMES))
    """Input names and the map of input values to the unit cube."""
    _loo_cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def objective(self) -> str:
        """Objective name of the spec."""
        return self.spec.objective

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs, in column order of X."""
        return self.space.names

    def predict_latent(self, Xq: ArrayLike, noise: bool = True) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """GP posterior mean and std in the fitted space (log space for log surfaces); Xq in input units.

        noise=True: the std of a new run's value (the fitted white noise included, as sklearn's predict gives it);
        noise=False: the std of the mean surface itself, which more runs shrink (R&W 2006 eq. 2.24 without the
        noise variance)."""
        mu, sigma = self.gp.predict(self.space.to_unit(Xq), return_std=True)
        sigma = np.asarray(sigma, dtype=float)
        if not noise:
            sigma = np.sqrt(np.maximum(sigma**2 - self.noise_level * self.y_scale**2, 0.0))
        return np.asarray(mu, dtype=float), sigma

    def predict(self, Xq: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mean and std in objective units.

        For log surfaces the 'mean' is the log-normal median exp(mu) (so mean < t exactly where
        P(Y < t) > 1/2) and the std is the log-normal standard deviation.
        """
        mu, sigma = self.predict_latent(Xq)
        if not self.spec.log:
            return mu, sigma
        with np.errstate(over="ignore", invalid="ignore"):
            std = np.sqrt(np.expm1(sigma**2) * np.exp(2.0 * mu + sigma**2))
        return np.exp(mu), std

    def to_latent(self, y: ArrayLike) -> NDArray[np.float64]:
        """Objective values (e.g. a threshold) mapped into the fitted space."""
        return self.spec.to_latent(y)

    def loo(self) -> LooResult:
        """Closed-form LOO with fixed hyperparameters (R&W 2006, eq. 5.12).

        K includes the white-noise term and the regressor's `alpha` jitter, in normalized-y space
        (normalization mean/scale held at their full-data values): residual_i = [K^-1 y]_i /
        [K^-1]_ii and variance_i = 1 / [K^-1]_ii, rescaled to the fitted space.
        """
        if "loo" not in self._loo_cache:
            self._loo_cache["loo"] = self._compute_loo()
        return self._loo_cache["loo"]

    def _compute_loo(self) -> LooResult:
        """Evaluate eq. 5.12 from one Cholesky factorisation of the training kernel matrix."""
        n = self.X_fit.shape[0]
        K = self.gp.kernel_(self.X_fit) + np.asarray(self.gp.alpha, dtype=float) * np.eye(n)
        factor = cho_factor(K, lower=True)
        K_inv = cho_solve(factor, np.eye(n))
        y_norm = (self.y_fit - self.y_mean) / self.y_scale
        diag = np.diag(K_inv)
        residual = (K_inv @ y_norm) / diag * self.y_scale
        variance = self.y_scale**2 / diag
        to_obj = self.spec.from_latent
        residual_obj = to_obj(self.y_fit) - to_obj(self.y_fit - residual)
        return LooResult(residual, variance, residual_obj, self.y_fit.copy())

    @property
    def q2(self) -> float:
        """LOO predictivity Q2 = 1 - PRESS / total sum of squares, in the fitted space."""
        res = self.loo().residual
        ss_tot = float(np.sum((self.y_fit - self.y_fit.mean()) ** 2))
        return float("nan") if ss_tot == 0.0 else 1.0 - float(np.sum(res**2)) / ss_tot

    @property
    def rmse(self) -> float:
        """Root-mean-square LOO residual in the fitted space."""
        return float(np.sqrt(np.mean(self.loo().residual ** 2)))

    @property
    def length_scales(self) -> dict[str, float]:
        """Fitted Matern length-scales per input, in unit-cube units (fractions of each input's domain)."""
        ls = np.atleast_1d(self.gp.kernel_.k1.k2.length_scale)
        return {name: float(v) for name, v in zip(self.space.names, ls)}

    @property
    def noise_level(self) -> float:
        """Fitted white-noise variance in normalized-y units."""
        return float(self.gp.kernel_.k2.noise_level)

    @property
    def noise_share(self) -> float:
        """Share of the fitted variance the GP puts in the white noise, noise / (signal + noise): above 0.5
        the surface is noise-dominated (its optimum is mostly the argmin of noise)."""
        signal = float(self.gp.kernel_.k1.k1.constant_value)
        return self.noise_level / (signal + self.noise_level)

    @property
    def bounds_hit(self) -> list[str]:
        """Names of hyperparameters within BOUND_RTOL (log-width fraction) of a bound."""
        return hyperparameters_at_bounds(self.gp.kernel_, input_names=self.space.names)


def hyperparameters_at_bounds(kernel: Kernel, rtol: float = BOUND_RTOL,
                              input_names: tuple[str, ...] = INPUT_NAMES) -> list[str]:
    """Hyperparameters whose log value is within `rtol` of the log-bounds width from a bound."""
    names = _theta_names(kernel, input_names)
    theta, bounds = kernel.theta, kernel.bounds
    width = bounds[:, 1] - bounds[:, 0]
    near = (theta - bounds[:, 0] <= rtol * width) | (bounds[:, 1] - theta <= rtol * width)
    return [name for name, hit in zip(names, near) if hit]


def _theta_names(kernel: Kernel, input_names: tuple[str, ...] = INPUT_NAMES) -> list[str]:
    """Readable names aligned with `kernel.theta` (anisotropic length-scales get input names)."""
    names: list[str] = []
    for hp in kernel.hyperparameters:
        if hp.fixed:
            continue
        short = hp.name.rsplit("__", 1)[-1]
        if hp.n_elements == 1:
            names.append(f"{short}[{input_names[0]}]" if short == "length_scale" and len(input_names) == 1 else short)
        else:
            names.extend(f"{short}[{input_names[i]}]" for i in range(hp.n_elements))
    return names


def make_kernel(dim: int = 2) -> Kernel:
    """C * Matern(nu=2.5, anisotropic over `dim` inputs) + White, all with finite bounds (normalized-y units)."""
    matern = Matern(
        length_scale=[0.3] * dim,
        length_scale_bounds=LENGTH_SCALE_BOUNDS,
        nu=2.5,
    )
    return ConstantKernel(1.0, CONSTANT_BOUNDS) * matern + WhiteKernel(1e-3, NOISE_BOUNDS)


def _space_for(X: NDArray[np.float64], space: InputSpace | None) -> InputSpace:
    """The given space, else the identity space of X's columns (named by default_names)."""
    if space is not None:
        return space
    return InputSpace.unit(default_names(X.shape[1] if X.ndim == 2 else 0))


def _check_inputs(X: ArrayLike, y: ArrayLike, space: InputSpace | None = None,
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate shapes: X (n, d) with d the space's inputs (any d >= 1 if no space is given), y (n,)."""
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float).ravel()
    d = space.dim if space is not None else (X.shape[1] if X.ndim == 2 and X.shape[1] >= 1 else "d")
    if X.ndim != 2 or X.shape[1] != d:
        raise ValueError(f"X must have shape (n, {d}), got {X.shape}")
    if X.shape[0] != y.shape[0]:
        raise ValueError(f"X has {X.shape[0]} rows but y has {y.shape[0]}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains non-finite values")
    return X, y


def prepare_targets(
    y: NDArray[np.float64], diverged: NDArray[np.bool_], spec: SurfaceSpec
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Apply the diverged policy; return (used mask, fitted-space targets for the used runs)."""
    if spec.diverged_policy == "mask":
        used = ~diverged
        y_obj = y[used]
    else:
        used = np.ones_like(diverged)
        if spec.clip is None:
            if diverged.any():
                raise ValueError(
                    f"{spec.objective}: diverged runs present but policy 'clip' has clip=None"
                )
            y_obj = y.copy()
        else:
            y_obj = np.where(diverged, spec.clip, np.minimum(y, spec.clip))
    if spec.log and np.any(y_obj <= 0):
        raise ValueError(f"{spec.objective}: log surface needs positive values")
    return used, spec.to_latent(y_obj)


def fit_surface(
    X: ArrayLike,
    y: ArrayLike,
    spec: SurfaceSpec,
    *,
    n_restarts: int = 5,
    random_state: int = 0,
    diverged: ArrayLike | None = None,
    space: InputSpace | None = None,
) -> Surface:
    """Fit a Kriging surface of one objective over the inputs of `space` (X in input units, shape (n, d)).

    Without `space`, X is (n, 2) on [0, 1]^2 (inputs beta, gamma). Non-finite y (and runs flagged in
    `diverged`, e.g. status == "diverged") are diverged runs, handled per `spec.diverged_policy`.
    Deterministic for a fixed `random_state`.
    """
    X, y = _check_inputs(X, y, space)
    space = _space_for(X, space)
    flagged = np.zeros(y.shape, bool) if diverged is None else np.asarray(diverged, bool).ravel()
    if flagged.shape != y.shape:
        raise ValueError(f"diverged has shape {flagged.shape}, expected {y.shape}")
    div = flagged | ~np.isfinite(y)
    used, y_fit = prepare_targets(y, div, spec)
    if used.sum() < 3:
        raise ValueError(f"{spec.objective}: need at least 3 usable runs, got {int(used.sum())}")
    gp = GaussianProcessRegressor(
        kernel=make_kernel(space.dim),
        normalize_y=True,
        n_restarts_optimizer=n_restarts,
        random_state=random_state,
    )
    X_fit = space.to_unit(X[used])
    gp.fit(X_fit, y_fit)
    y_mean, y_scale = _normalization(y_fit)
    return Surface(
        spec=spec, gp=gp, X_raw=X, y_raw=y, diverged=div, used=used,
        X_fit=X_fit, y_fit=y_fit, y_mean=y_mean, y_scale=y_scale, space=space,
    )


def _normalization(y: NDArray[np.float64]) -> tuple[float, float]:
    """Mean and std as used by sklearn's normalize_y (a zero std is replaced by 1)."""
    scale = float(np.std(y))
    return float(np.mean(y)), (scale if scale > 10 * np.finfo(float).eps else 1.0)


@dataclass(frozen=True)
class ConstantStability:
    """P(stable) that is the same everywhere; used when all runs share one outcome."""

    p: float

    def predict_proba_stable(self, Xq: ArrayLike) -> NDArray[np.float64]:
        """Constant probability of a stable (non-diverged) run at each query point."""
        return np.full(np.atleast_2d(np.asarray(Xq, dtype=float)).shape[0], self.p)


@dataclass(frozen=True, eq=False)
class GPStability:
    """GP classifier (Laplace approximation, R&W 2006 ch. 3) of stable vs diverged runs."""

    gpc: GaussianProcessClassifier
    space: InputSpace = field(default_factory=lambda: InputSpace.unit(INPUT_NAMES))
    """Input names and the map of input values to the unit cube the classifier was fitted in."""

    def predict_proba_stable(self, Xq: ArrayLike) -> NDArray[np.float64]:
        """P(stable) at each query point (input units)."""
        proba = self.gpc.predict_proba(self.space.to_unit(Xq))
        return proba[:, list(self.gpc.classes_).index(1)]


def divergence_classifier(
    X: ArrayLike,
    diverged_bool: ArrayLike,
    *,
    n_restarts: int = 2,
    random_state: int = 0,
    space: InputSpace | None = None,
) -> ConstantStability | GPStability:
    """Classifier of P(stable) over the inputs (X in input units; see fit_surface for `space`); constant if
    all runs share one outcome."""
    X = np.asarray(X, dtype=float)
    stable = (~np.asarray(diverged_bool, dtype=bool)).astype(int).ravel()
    if X.ndim != 2 or X.shape[0] != stable.shape[0]:
        raise ValueError(f"X shape {X.shape} does not match {stable.shape[0]} labels")
    if stable.min() == stable.max():
        return ConstantStability(float(stable[0]))
    space = _space_for(X, space)
    X = space.to_unit(X)
    kernel = ConstantKernel(1.0, CONSTANT_BOUNDS) * RBF(
        length_scale=[0.3] * X.shape[1], length_scale_bounds=LENGTH_SCALE_BOUNDS
    )
    gpc = GaussianProcessClassifier(
        kernel=kernel, n_restarts_optimizer=n_restarts, random_state=random_state
    )
    return GPStability(gpc.fit(X, stable), space)
