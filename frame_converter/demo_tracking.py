"""The demo's tracking-satellite geometry (seed 002, Problem 1), without rclpy.

`frame_converter.demo` builds its track from these, and the tests check them against the
seed's numbers; they are not part of the package's math API.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import as_scalars, check_batch, FloatArray
from .rotations import compose_rotations, matmul

__all__ = ['tracking_dcm_enu', 'tracking2enu']

# Axes of the frame reached by a rotation of 180 degrees about (0, 1, 1)/sqrt(2): it carries
# the axes (x, y, z) of the seed's intermediate frame to (-E, U, N), so the tracking frame's
# second rotation is a plain rotation about axis 2 followed by this relabelling.
_RELABEL = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def tracking_dcm_enu(phi: ArrayLike, theta: ArrayLike) -> FloatArray:
    """C_b^enu of a tracking frame whose axis b1 points along the line of sight.

    `phi` is the line of sight's angle from the local vertical (zenith angle) and `theta`
    its horizontal angle measured from West towards North, both radians; so azimuth (from
    North through East) is theta - pi/2 and elevation is pi/2 - phi. Built, as in seed 002
    Problem 1, from successive elementary rotations: b -> c is a turn about b3 by
    phi - pi/2, c -> ENU a turn about c2 by theta and an axis relabelling.
    """
    phi_ = as_scalars(phi, 'phi')
    theta_ = as_scalars(theta, 'theta')
    check_batch((phi_, 0), (theta_, 0))
    c_b_c = compose_rotations([(3, phi_ - math.pi / 2)])
    c_c_enu = matmul(_RELABEL, compose_rotations([(2, theta_)]))
    return matmul(c_c_enu, c_b_c)


def tracking2enu(d: ArrayLike, phi: ArrayLike, theta: ArrayLike) -> FloatArray:
    """ENU components of a vector of length `d` along the tracking frame's axis b1.

    See `tracking_dcm_enu` for the angles; the result has the unit of `d`.
    """
    d_ = as_scalars(d, 'd')
    dcm = tracking_dcm_enu(phi, theta)
    check_batch((d_, 0), (dcm, 2))
    return dcm[..., :, 0] * d_[..., None]
