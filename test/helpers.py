"""Random states for the core tests: worldwide, near the poles and across the antimeridian."""

from __future__ import annotations

import numpy as np

import frame_converter as fc


def random_geodetic(rng: np.random.Generator, n: int, h_min: float = -10e3,
                    h_max: float = 40000e3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return latitudes, longitudes (rad) and heights (m), a third of them at the edges."""
    lat = np.arcsin(rng.uniform(-1.0, 1.0, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    k = n // 6
    # Within 1e-9 deg of the poles, on them, and within 1e-9 deg of +-180 deg.
    lat[:k] = np.radians(90.0 - rng.uniform(0.0, 1e-9, k)) * rng.choice([-1.0, 1.0], k)
    lat[k:k + 4] = [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2]
    lon[2 * k:3 * k] = np.radians(180.0 - rng.uniform(0.0, 1e-9, k)) * rng.choice([-1, 1], k)
    lon[3 * k] = np.pi
    h = np.where(rng.random(n) < 0.5, rng.uniform(h_min, h_max, n),
                 np.clip(10 ** rng.uniform(-3, 7.6, n) * rng.choice([-1, 1], n), h_min, h_max))
    return lat, lon, h


def random_states(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Return ECEF kinematic states of vehicles and spacecraft, with attitudes and times."""
    lat, lon, h = random_geodetic(rng, n)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return {
        'r': fc.geodetic2ecef(lat, lon, h),
        'v': rng.normal(scale=300.0, size=(n, 3)),
        'a': rng.normal(scale=20.0, size=(n, 3)),
        'w': rng.normal(scale=0.5, size=(n, 3)),
        'c': fc.quat2dcm(q),
        'dt': rng.uniform(-1e5, 1e9, n),
        'lat': lat, 'lon': lon, 'h': h,
    }


def geodetic_error_m(lat, lon, h, lat_ref, lon_ref, h_ref) -> np.ndarray:
    """Return the distance-like error (m) between two geodetic positions, per component max."""
    r_n, r_e = fc.radii_of_curvature(lat_ref)
    dlon = np.angle(np.exp(1j * (lon - lon_ref)))
    return np.maximum.reduce([np.abs(lat - lat_ref) * (r_n + h_ref),
                              np.abs(dlon) * (r_e + h_ref) * np.cos(lat_ref),
                              np.abs(h - h_ref)])
