"""Exact and lubrication-theory answers for oil inside a turning cylinder (the roller-bearing case).

Rimming flow (2D section normal to the axis; Moffatt 1977, J. Mec. 16:651; Ruschak & Scriven 1976, J. Fluid
Mech. 76:113 for the film on a rotating cylinder). A thin film of thickness h(phi) << R lines the inside of a
cylinder of radius R (m) turning at omega (rad/s); phi is the wall's angle from the horizontal through the
axis, measured in the turning direction from the side where the wall rises (there gravity g acts against the
wall's motion with its full tangential component g cos(phi)). No slip at the wall, no stress at the free surface
and the lubrication approximation give the flux per unit length along the axis (m^2/s)

    q = omega R h - g h^3 cos(phi) / (3 nu),

constant around the circumference in steady flow. On the rising side (cos phi = 1) q(h) has its largest value
at h* = sqrt(nu omega R / g): a steady film that goes all the way round exists only for

    q <= q_max = (2/3) omega R sqrt(nu omega R / g);

with more oil the film cannot carry it up and the oil collects in a pool (the pool-to-rimming transition). The
film's area per unit length is A = R * integral of h dphi; `max_film_area` is A at q_max.

Fast rotation, 3D (inclined axis): in the turning frame the free surface of a ring of oil is an equipotential of
the centrifugal and the along-axis gravity potentials, -omega^2 r^2/2 + g sin(theta) z = const, so its inner radius
obeys r_i(z)^2 = r0^2 + (2 g sin(theta)/omega^2) z (z up the slope, theta the axis' angle to the horizontal); the
cross-axis component g cos(theta) turns with the frame and averages out as cos(theta)/Fr_R -> 0, Fr_R =
omega^2 R / g. `ring_inner_radius` fixes r0 by the oil volume, with a shaft of radius r_shaft inside.

At rest (3D, inclined axis): the oil is the annulus r_shaft < r < R, |z| < L/2 below a level plane normal to
gravity; `rest_slice_volumes` integrates its cross-sections slice by slice along the axis."""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq


def rimming_q_max(omega: float, radius: float, nu: float, g: float = 9.81) -> float:
    """Largest flux q_max = (2/3) omega R sqrt(nu omega R / g) (m^2/s) a film can carry round the cylinder."""
    return 2.0 / 3.0 * omega * radius * math.sqrt(nu * omega * radius / g)


def rimming_film(phi, q: float, omega: float, radius: float, nu: float, g: float = 9.81) -> np.ndarray:
    """Film thickness h(phi) (m) carrying flux q (m^2/s): the root of g cos(phi) h^3/(3 nu) - omega R h + q = 0
    on the branch through h = q/(omega R) where cos(phi) = 0 (the thin film; on the descending side, cos < 0,
    it is the only positive root). Raises ValueError when q > q_max (no film on the rising side)."""
    if q < 0.0:
        raise ValueError(f"q = {q:g} m^2/s: allowed q >= 0")
    q_max = rimming_q_max(omega, radius, nu, g)
    if q > q_max * (1.0 + 1e-12):
        raise ValueError(f"q = {q:.4g} m^2/s above q_max = {q_max:.4g} m^2/s: the film breaks into a pool")
    u = omega * radius
    h_star = math.sqrt(nu * u / g)
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    out = np.empty_like(phi)
    for k, c in enumerate(np.cos(phi)):
        a = g * c / (3.0 * nu)
        if q == 0.0:
            out[k] = 0.0
        elif abs(a) * (q / u) ** 2 < 1e-14 * u:
            out[k] = q / u
        elif a > 0.0:  # rising side: the smaller positive root lies below the maximum of q(h) at h*/sqrt(c)
            hi = h_star / math.sqrt(c)
            out[k] = brentq(lambda h: u * h - a * h**3 - q, 0.0, hi, xtol=1e-15 * hi, rtol=1e-13)
        else:  # descending side: u h + |a| h^3 = q, one positive root below q/u
            out[k] = brentq(lambda h: u * h - a * h**3 - q, 0.0, q / u, xtol=1e-15 * q / u, rtol=1e-13)
    return out


def film_area(q: float, omega: float, radius: float, nu: float, g: float = 9.81, points: int = 2048) -> float:
    """Oil area per unit axial length (m^2) of the steady film with flux q: R * integral_0^2pi h dphi."""
    phi = (np.arange(points) + 0.5) * (2.0 * math.pi / points)
    return float(radius * rimming_film(phi, q, omega, radius, nu, g).sum() * (2.0 * math.pi / points))


def max_film_area(omega: float, radius: float, nu: float, g: float = 9.81) -> float:
    """The most oil (m^2 per unit length) a full-circumference film holds; more forms a pool."""
    return film_area(rimming_q_max(omega, radius, nu, g), omega, radius, nu, g)


def rimming_flux_for_area(area: float, omega: float, radius: float, nu: float, g: float = 9.81) -> float:
    """The flux q (m^2/s) of the steady film holding `area` m^2 per unit length; ValueError in the pool regime."""
    top = max_film_area(omega, radius, nu, g)
    if area > top:
        raise ValueError(f"area {area:.4g} m^2 above the film's maximum {top:.4g} m^2 at omega = {omega:g} rad/s: "
                         "pool regime, no steady full film")
    if area <= 0.0:
        return 0.0
    q_max = rimming_q_max(omega, radius, nu, g)
    return brentq(lambda q: film_area(q, omega, radius, nu, g) - area, 0.0, q_max, rtol=1e-12)


def ring_inner_radius(z, volume: float, radius: float, length: float, omega: float, theta: float,
                      r_shaft: float = 0.0, g: float = 9.81) -> np.ndarray:
    """Inner radius r_i(z) (m) of the oil ring at fast rotation in a housing of radius R and length L (axial
    coordinate z in [0, L] up the slope, axis at theta rad to the horizontal) holding `volume` m^3 around a shaft
    of radius r_shaft: r_i^2 = clip(r0^2 + (2 g sin(theta)/omega^2) z, r_shaft^2, R^2), r0 from the volume."""
    k = 2.0 * g * math.sin(theta) / omega**2
    zz = (np.arange(4096) + 0.5) * (length / 4096)

    def held(c):
        return math.pi * float(np.sum(radius**2 - np.clip(c + k * zz, r_shaft**2, radius**2)) * (length / 4096))

    full = math.pi * (radius**2 - r_shaft**2) * length
    if not 0.0 <= volume <= full:
        raise ValueError(f"volume {volume:.4g} m^3: allowed 0 to the annulus' {full:.4g} m^3")
    lo, hi = r_shaft**2 - abs(k) * length - radius**2, radius**2 + abs(k) * length
    c = brentq(lambda c: held(c) - volume, lo, hi, xtol=1e-16, rtol=1e-13)
    return np.sqrt(np.clip(c + k * np.asarray(z, dtype=float), r_shaft**2, radius**2))


def disc_area_below(a: float, y) -> np.ndarray:
    """Area (m^2) of the disc of radius a (m) centred at the origin below the line at height y (m)."""
    y = np.clip(np.asarray(y, dtype=float), -a, a)
    return a * a * (math.pi - np.arccos(y / a)) + y * np.sqrt(np.maximum(a * a - y * y, 0.0))


def rest_slice_volumes(level: float, theta: float, radius: float, length: float, r_shaft: float = 0.0,
                       bins: int = 10, points: int = 400) -> np.ndarray:
    """Oil volume (m^3) per axial slice of the annulus r_shaft < r < R (m), |z| < L/2 (z up the slope, axis at
    theta rad to the horizontal) below the level (m, along up = (0, cos theta, sin theta)): the cross-section at
    z holds the annulus below y = (level - z sin theta) / cos theta (midpoint rule, `points` per slice)."""
    dz = length / bins
    z = -0.5 * length + (np.arange(bins * points) + 0.5) * (dz / points)
    y = (level - z * math.sin(theta)) / math.cos(theta)
    area = disc_area_below(radius, y) - (disc_area_below(r_shaft, y) if r_shaft > 0.0 else 0.0)
    return area.reshape(bins, points).sum(axis=1) * (dz / points)
