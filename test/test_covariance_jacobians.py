"""Every output covariance of every mode against J Sigma J^T, J the conversion's own Jacobian.

J is the central finite-difference Jacobian of `converter.convert_odometry` /
`converter.convert_imu` themselves: perturb one input component, run the conversion, read the
output; nothing here re-codes a conversion. The error parametrisation (README, Conventions):

- Odometry input x = (dr, psi, dv, dw). dr perturbs r_eb^e; psi is a small rotation about the
  PARENT (ECEF) axes, C_b^e' = exp([psi x]) C_b^e; dv, dw perturb the twist in the axes it is
  given in (child or parent, per twist_frame). Sigma = diag(pose_cov, twist_cov): pose and
  twist errors uncorrelated, each full (position/attitude and linear/angular correlated).
- Odometry output y = (r, psi_out, v, w) with psi_out the output attitude's error about the
  OUTPUT parent frame's axes, C_b^out' C_b^out^T = exp([psi_out x]) (ECI axes, the origin's
  or the body's own NED/ENU axes per ned_mode); the twist in the axes the output uses.
  nav_msgs holds only the pose 6x6 and twist 6x6, so the pose/twist cross-covariance of y is
  not compared; but the twist's dependence on the input pose is part of J and of the check:
  twist_cov_out = J_tt S_t J_tt^T + J_tp S_p J_tp^T (ECI: v_ib depends on the position
  through omega_ie x r, and in child axes on the attitude through C_e^b (omega_ie x r) and
  C_e^b omega_ie; local-level NED/ENU: on the position through the axes and the transport
  rate, in child axes on the attitude through C_n^b omega_en and v^n = C_b^n v^b).
- Imu input x = (psi, dw, da, dr_fix, dv_fix): psi as above about ECEF axes (the parent frame),
  the angular rate and acceleration as vectors, and the Fix's r and v_e (ECEF), which the
  ECI acceleration (a_ib^i = C a + 2 C' v + C'' r) and the local-level axes and transport
  rate use; Sigma = diag(q_cov, w_cov, a_cov, fix.r_cov, fix.v_cov). Sensor-framed Imus
  (ecef_framed False) convert only the orientation; their w and a pass through.
  Output y = (psi_out, w, a), psi_out about the output frame's axes as above; sensor_msgs
  holds each field's 3x3, not their cross-covariances, so those three blocks are compared.
- Imu through the fix: the same Imu outputs as functions of the Odometry's (dr, psi, dv, dw)
  too, J taken through convert_odometry (which makes the fix) and convert_imu, with
  Sigma = diag(pose_cov, twist_cov): this checks the fix's own r_cov and v_cov.

Each input covariance is also tested on its own (the others zero), so that a term small
next to the others (the transport rate, omega_ie x r, C'' r) is still checked to full
relative precision: the conversion is linear in the covariances, so the sum of the sources
is the 'all' case, which is checked too.

Comparison: for each 3x3 sub-block (a, b) of the expected E,
|G_ab - E_ab|_F <= 1e-6 |E_ab|_F + 1e-8 sqrt(|E_aa|_F |E_bb|_F). The relative 1e-6 is the
issue's; the floor is the finite-difference error (below 1e-8 of the block scale, see the
step sizes), and matters only for a cross block that is nearly zero.

Every first-order term is checked, among them the small ones: the local-level axes turn
with a position error (by K C_e^n dr, K of eq. 5.44), which reaches the attitude, the
twist and the Imu through the fix; the transport rate's own dependence on L and h; and the
attitude error that v_e = C_b^e v^b carries when the twist is in child axes.
"""

from __future__ import annotations

from collections.abc import Callable
import dataclasses
import functools
import itertools
import math

import numpy as np
import pytest

import frame_converter as fc
from frame_converter import _cdr, _pipeline, converter as cv

RTOL = 1e-6
FLOOR = 1e-8

# Unix-epoch stamp (UTC), 2026-01-01T12:20:34.567890123Z, read by eci_model 'gcrs'; 'groves'
# measures from T0, 5000 s earlier (a 21 deg Earth turn).
STAMP = (1767270034, 567890123)
T0 = STAMP[0] - 5000.0
ORIGIN = {'latitude': 48.1, 'longitude': 11.6, 'altitude': 500.0}

# Finite-difference steps, chosen per quantity. Central differences err by truncation
# h^2 |f'''| / 6 and by rounding ~eps |f| / h (eps = 2.2e-16), relative to f'.
# - position, 10 m: outputs are linear in r except through the geodetic position of the
#   local-level axes, whose scale is R ~ 6.4e6 m, so truncation ~ (10 / 6.4e6)^2 / 6 = 4e-13;
#   rounding: r ~ 6.4e6 m carries 1.4e-9 m, over 20 m 7e-11 of a unit gain; the smallest
#   gain, 1/R of the local-level axes' turn (1.6e-7 rad/m), is read off attitudes good to
#   ~1e-16 rad, 3e-11 of it. A smaller step (1e-2 m) would cost 1e3 in rounding and also
#   resolve the geodetic iteration's sub-micrometre noise.
# - attitude, 1e-4 rad: truncation h^2 / 6 = 1.7e-9; the worst rounding is the ECI angular
#   rate's C_e^b omega_ie term, a gain of 7.3e-5 on a rate of 0.1 rad/s:
#   eps 0.1 / (2e-4 7.3e-5) = 1.5e-9. (1e-6 rad would make that 1.5e-7.)
# - velocity 1 m/s, angular rate 1e-2 rad/s, acceleration 0.1 m/s^2: every output is linear
#   in them (eq. 5.44 is linear in v), so there is no truncation error and a large step only
#   shrinks rounding (eps |f| / h < 1e-13).
# The resulting J is good to ~3e-9 relative, so J Sigma J^T to ~1e-8: the floor above.
# Measured: where the converter agrees, the worst block is off by 1e-8 of its norm (the
# child-axes ECI twist from the pose, the C_e^b omega_ie term's rounding); steps ten times
# smaller give 1e-7 (rounding grows as 1/h), ten times larger 3e-7 (truncation, as h^2).
STEP_R = 10.0
STEP_PSI = 1e-4
STEP_V = 1.0
STEP_W = 1e-2
STEP_A = 0.1

MODES = list(itertools.product(cv.TWIST_FRAMES, cv.NED_MODES, cv.ECI_MODELS))
OUTPUTS = cv.OUTPUT_FRAMES


def _mode_id(mode: tuple[str, str, str]) -> str:
    return '-'.join(mode)


# The options of the cases written before imu_orientation_reference: a sensor-framed
# orientation relative to ECEF, the reading they were written for.
ECEF_READING = (('imu_orientation_reference', 'ecef'),)


def _settings(mode: tuple[str, str, str],
              options: tuple[tuple[str, str], ...] = ECEF_READING) -> cv.Settings:
    twist_frame, ned_mode, eci_model = mode
    return cv.Settings(**ORIGIN, t0=T0, twist_frame=twist_frame, ned_mode=ned_mode,
                       eci_model=eci_model, outputs=OUTPUTS, **dict(options))


def _rotation(psi: np.ndarray) -> np.ndarray:
    """exp([psi x]), Rodrigues' formula: the small-rotation perturbation of the docstring."""
    theta = float(np.linalg.norm(psi))
    k = fc.skew(psi)
    if theta == 0.0:
        return np.eye(3)
    return np.eye(3) + math.sin(theta) / theta * k + (1.0 - math.cos(theta)) / theta ** 2 * k @ k


def _rotation_vector(m: np.ndarray) -> np.ndarray:
    """Return psi with exp([psi x]) = m, for a rotation m near the identity (the inverse)."""
    s = fc.unskew(m)
    ns = float(np.linalg.norm(s))
    if ns == 0.0:
        return s
    return s * math.atan2(ns, 0.5 * (np.trace(m) - 1.0)) / ns


def _perturb_q(q: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """q_b^e of exp([psi x]) C_b^e: the attitude error about the parent frame's axes."""
    return fc.dcm2quat(_rotation(psi) @ fc.quat2dcm(q))


def _spd(rng: np.random.Generator, sigmas: list[float]) -> np.ndarray:
    """Return a random covariance with the given standard deviations and full correlations."""
    n = len(sigmas)
    a = rng.normal(size=(n, n))
    m = a @ a.T + 0.5 * n * np.eye(n)
    d = np.asarray(sigmas) / np.sqrt(np.diag(m))
    cov = d[:, None] * m * d[None, :]
    return 0.5 * (cov + cov.T)   # exactly symmetric, as a sender's would be


def _ecef_attitude(lat: float, lon: float, roll: float, pitch: float,
                   yaw: float) -> np.ndarray:
    return fc.dcm2quat(fc.ned_dcm(lat, lon).T @ fc.euler2dcm(roll, pitch, yaw))


@dataclasses.dataclass(frozen=True)
class State:
    """One vehicle state: the Odometry's and the Imu's numbers (ECEF, or the twist's axes)."""

    r: np.ndarray
    q: np.ndarray
    v: np.ndarray
    w: np.ndarray
    imu_q: np.ndarray
    imu_w: np.ndarray
    imu_a: np.ndarray


def _state(lat_deg: float, lon_deg: float, h: float, euler: tuple[float, float, float],
           v: list[float], w: list[float]) -> State:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    return State(r=fc.geodetic2ecef(lat, lon, h), q=_ecef_attitude(lat, lon, *euler),
                 v=np.array(v), w=np.array(w),
                 imu_q=_ecef_attitude(lat, lon, euler[0] + 0.3, euler[1] - 0.1, euler[2] + 1.0),
                 imu_w=np.array(w[::-1]), imu_a=np.array([1.5, -2.0, 0.7]))


# On the surface 25 km from the origin, and at altitude on another continent.
STATES = {
    'surface': _state(48.3, 11.9, 520.0, (0.1, -0.2, 2.0), [80.0, -60.0, 5.0],
                      [0.05, -0.1, 0.08]),
    'altitude': _state(-33.9, 151.2, 10700.0, (-0.3, 0.15, -2.5), [-95.0, 40.0, -30.0],
                       [-0.12, 0.03, 0.1]),
}

_RNG = np.random.default_rng(20261213)
# Pose: 30 m, 1 mrad; twist: 2 cm/s, 1e-5 rad/s (a navigation-grade INS).
POSE_COV = _spd(_RNG, [30.0, 20.0, 40.0, 1e-3, 2e-3, 1.5e-3])
TWIST_COV = _spd(_RNG, [0.02, 0.03, 0.025, 1e-5, 2e-5, 1.5e-5])
# Imu: 10 mrad, 1e-3 rad/s, 1e-2 m/s^2.
Q_COV = _spd(_RNG, [1e-2, 2e-2, 1.5e-2])
W_COV = _spd(_RNG, [1e-3, 2e-3, 1.5e-3])
A_COV = _spd(_RNG, [1e-2, 3e-2, 2e-2])
ZERO3 = np.zeros((3, 3))
ZERO6 = np.zeros((6, 6))


def _central_jacobian(f: Callable[[np.ndarray], dict[str, list[np.ndarray]]],
                      steps: np.ndarray) -> dict[str, np.ndarray]:
    """d(outputs)/dx by central differences, one column per input component.

    f maps a perturbation x to, per output, a list of vectors and DCMs C_b^out. A DCM's rows
    are log(C(+h) C(-h)^T) / 2h: the output attitude's error about the output frame's axes,
    with the O(h^2) error of a central difference (the h^2 terms cancel in the product).
    """
    cols: dict[str, list[np.ndarray]] = {}
    for k, h in enumerate(steps):
        e = np.zeros(len(steps))
        e[k] = h
        plus, minus = f(e), f(-e)
        for name, p in plus.items():
            parts = [_rotation_vector(a @ b.T) if a.ndim == 2 else a - b
                     for a, b in zip(p, minus[name])]
            cols.setdefault(name, []).append(np.concatenate(parts) / (2.0 * h))
    return {name: np.stack(c, axis=1) for name, c in cols.items()}


def _blocks_disagreeing(expected: np.ndarray, got: np.ndarray,
                        pairs: list[tuple[int, int]]) -> list[str]:
    """Describe the 3x3 sub-blocks (a, b) of `got` off `expected` beyond the tolerance."""
    out = []
    for a, b in pairs:
        e = expected[3 * a:3 * a + 3, 3 * b:3 * b + 3]
        g = got[3 * a:3 * a + 3, 3 * b:3 * b + 3]
        scale = math.sqrt(np.linalg.norm(expected[3 * a:3 * a + 3, 3 * a:3 * a + 3])
                          * np.linalg.norm(expected[3 * b:3 * b + 3, 3 * b:3 * b + 3]))
        err = float(np.linalg.norm(g - e))
        if not err <= RTOL * np.linalg.norm(e) + FLOOR * scale:
            out.append(f'block {a}{b}: |error| {err:.3g}, |expected| '
                       f'{np.linalg.norm(e):.3g} (relative {err / max(scale, 1e-300):.3g} of '
                       f'the block scale)')
    return out


# --- Odometry ------------------------------------------------------------------------------

ODOM_STEPS = np.array([STEP_R] * 3 + [STEP_PSI] * 3 + [STEP_V] * 3 + [STEP_W] * 3)


def _odometry(state: State, x: np.ndarray, pose_cov: np.ndarray | None,
              twist_cov: np.ndarray | None) -> cv.OdometryState:
    return cv.OdometryState(r=state.r + x[:3], q=_perturb_q(state.q, x[3:6]),
                            v=state.v + x[6:9], w=state.w + x[9:12],
                            pose_cov=pose_cov, twist_cov=twist_cov)


@functools.lru_cache(maxsize=None)
def odometry_jacobians(mode: tuple[str, str, str], state_name: str) -> dict[str, np.ndarray]:
    """Per output, the 12x12 d(r, psi_out, v, w)/d(dr, psi, dv, dw) of convert_odometry."""
    settings, state = _settings(mode), STATES[state_name]

    def f(x: np.ndarray) -> dict[str, list[np.ndarray]]:
        outs, _ = cv.convert_odometry(settings, STAMP, _odometry(state, x, None, None))
        return {k: [o.r, fc.quat2dcm(o.q), o.v, o.w] for k, o in outs.items()}

    return _central_jacobian(f, ODOM_STEPS)


# Sources: which input covariances are non-zero (the others are zero, still "provided").
ODOM_SOURCES = {'all': (POSE_COV, TWIST_COV), 'pose': (POSE_COV, ZERO6),
                'twist': (ZERO6, TWIST_COV)}
# The output blocks: pose rows/columns 0:6 of y, twist 6:12; 3x3 sub-blocks 0 and 1 of each.
ALL_PAIRS = [(0, 0), (0, 1), (1, 0), (1, 1)]


def _odometry_case(mode: tuple[str, str, str], state_name: str, output: str, field: str,
                   source: str) -> tuple[np.ndarray, np.ndarray]:
    """Return (expected, converter's) covariance of one output field."""
    pose_cov, twist_cov = ODOM_SOURCES[source]
    outs, _ = cv.convert_odometry(_settings(mode), STAMP,
                                  _odometry(STATES[state_name], np.zeros(12), pose_cov,
                                            twist_cov))
    jac = odometry_jacobians(mode, state_name)[output]
    sigma = np.zeros((12, 12))
    sigma[:6, :6], sigma[6:, 6:] = pose_cov, twist_cov
    expected = jac @ sigma @ jac.T
    rows = slice(0, 6) if field == 'pose' else slice(6, 12)
    got = outs[output].pose_cov if field == 'pose' else outs[output].twist_cov
    assert got is not None
    return expected[rows, rows], got


ODOM_CASES = [(m, s, o, fld, src) for m in MODES for s in STATES for o in OUTPUTS
              for fld, srcs in (('pose', ('all',)), ('twist', ('all', 'pose', 'twist')))
              for src in srcs]


def _odom_id(case: tuple) -> str:
    m, s, o, fld, src = case
    return f'{_mode_id(m)}-{s}-{o}-{fld}-from_{src}'


# --- Imu -----------------------------------------------------------------------------------

IMU_STEPS = np.array([STEP_PSI] * 3 + [STEP_W] * 3 + [STEP_A] * 3 + [STEP_R] * 3
                     + [STEP_V] * 3)
# nav_msgs' Imu holds the 3x3 covariance of each field, not their cross-covariances.
FIELD_PAIRS = [(0, 0), (1, 1), (2, 2)]


@functools.lru_cache(maxsize=None)
def base_fix(mode: tuple[str, str, str], state_name: str) -> cv.Fix:
    """Return the Fix convert_odometry makes of the state (POSE_COV, TWIST_COV)."""
    state = STATES[state_name]
    _, fix = cv.convert_odometry(_settings(mode), STAMP,
                                 _odometry(state, np.zeros(12), POSE_COV, TWIST_COV))
    return fix


def _moved_fix(fix: cv.Fix, dr: np.ndarray, dv: np.ndarray) -> cv.Fix:
    """Return the fix at r + dr, v_e + dv, its geodetic position (if any) moved too."""
    r = fix.r + dr
    geodetic = None if fix.geodetic is None \
        else tuple(float(c) for c in fc.ecef2geodetic(r))
    return cv.Fix(r=r, v_e=fix.v_e + dv, r_cov=fix.r_cov, v_cov=fix.v_cov, rv_cov=fix.rv_cov,
                  geodetic=geodetic, stamp_ns=fix.stamp_ns)


def _imu(state: State, x: np.ndarray, covs: tuple[np.ndarray, ...]) -> cv.ImuState:
    return cv.ImuState(q=_perturb_q(state.imu_q, x[:3]), w=state.imu_w + x[3:6],
                       a=state.imu_a + x[6:9], q_cov=covs[0], w_cov=covs[1], a_cov=covs[2])


@functools.lru_cache(maxsize=None)
def imu_jacobians(mode: tuple[str, str, str], state_name: str,
                  ecef_framed: bool, options: tuple[tuple[str, str], ...] = ECEF_READING
                  ) -> dict[str, np.ndarray]:
    """Per output, 9x15 d(psi_out, w, a)/d(psi, dw, da, dr_fix, dv_fix) of convert_imu."""
    settings, state = _settings(mode, options), STATES[state_name]
    fix = base_fix(mode, state_name)

    def f(x: np.ndarray) -> dict[str, list[np.ndarray]]:
        outs, missing = cv.convert_imu(settings, STAMP, _imu(state, x, (None,) * 3),
                                       ecef_framed, _moved_fix(fix, x[9:12], x[12:15]))
        assert not missing
        return {k: [fc.quat2dcm(o.q), o.w, o.a] for k, o in outs.items()}

    return _central_jacobian(f, IMU_STEPS)


IMU_SOURCES = ('all', 'imu', 'fix_r', 'fix_v')


def _imu_covariances(out: cv.ImuState) -> np.ndarray:
    """Return diag(q_cov, w_cov, a_cov) of an Imu output, 9x9."""
    got = np.zeros((9, 9))
    for k, cov in enumerate((out.q_cov, out.w_cov, out.a_cov)):
        assert cov is not None
        got[3 * k:3 * k + 3, 3 * k:3 * k + 3] = cov
    return got


def _imu_case(mode: tuple[str, str, str], state_name: str, ecef_framed: bool, output: str,
              source: str, options: tuple[tuple[str, str], ...] = ECEF_READING
              ) -> tuple[np.ndarray, np.ndarray]:
    """Return the expected 9x9 covariance of (q, w, a) of one output and the converter's."""
    own = (Q_COV, W_COV, A_COV) if source in ('all', 'imu') else (ZERO3,) * 3
    fix = base_fix(mode, state_name)
    fix = cv.Fix(r=fix.r, v_e=fix.v_e, r_cov=fix.r_cov if source in ('all', 'fix_r') else ZERO3,
                 v_cov=fix.v_cov if source in ('all', 'fix_v') else ZERO3, rv_cov=None,
                 geodetic=fix.geodetic, stamp_ns=fix.stamp_ns)
    assert fix.r_cov is not None and fix.v_cov is not None
    outs, _ = cv.convert_imu(_settings(mode, options), STAMP,
                             _imu(STATES[state_name], np.zeros(9), own), ecef_framed, fix)
    sigma = np.zeros((15, 15))
    for k, cov in enumerate((*own, fix.r_cov, fix.v_cov)):
        sigma[3 * k:3 * k + 3, 3 * k:3 * k + 3] = cov
    jac = imu_jacobians(mode, state_name, ecef_framed, options)[output]
    expected = jac @ sigma @ jac.T
    return expected, _imu_covariances(outs[output])


IMU_CASES = [(m, s, framed, o, src) for m in MODES for s in STATES for framed in (True, False)
             for o in OUTPUTS for src in IMU_SOURCES]


def _imu_id(case: tuple) -> str:
    m, s, framed, o, src = case
    return f'{_mode_id(m)}-{s}-{"ecef" if framed else "sensor"}-{o}-from_{src}'


# --- Imu through the Odometry's fix ------------------------------------------------------
# The same Imu outputs, now as functions of the Odometry's numbers too: convert_odometry makes
# the fix, convert_imu uses it, and J is taken through both. This checks the fix's own
# covariances (r_cov = the pose's position block, v_cov = the twist's linear block turned
# into ECEF axes) as the Imu conversion reads them. ECEF-framed only: a sensor-framed Imu
# reads the fix only for the local-level axes, which the 'fix_r' source above covers.

CHAIN_STEPS = np.concatenate([ODOM_STEPS, IMU_STEPS[:9]])
CHAIN_SOURCES = {'pose': (POSE_COV, ZERO6), 'twist': (ZERO6, TWIST_COV)}


@functools.lru_cache(maxsize=None)
def chain_jacobians(mode: tuple[str, str, str], state_name: str) -> dict[str, np.ndarray]:
    """Per output, 9x21 d(psi_out, w, a)/d(odometry dr, psi, dv, dw; imu psi, dw, da)."""
    settings, state = _settings(mode), STATES[state_name]

    def f(x: np.ndarray) -> dict[str, list[np.ndarray]]:
        _, fix = cv.convert_odometry(settings, STAMP, _odometry(state, x[:12], None, None))
        outs, missing = cv.convert_imu(settings, STAMP, _imu(state, x[12:], (None,) * 3),
                                       True, fix)
        assert not missing
        return {k: [fc.quat2dcm(o.q), o.w, o.a] for k, o in outs.items()}

    return _central_jacobian(f, CHAIN_STEPS)


def _chain_case(mode: tuple[str, str, str], state_name: str, output: str,
                source: str) -> tuple[np.ndarray, np.ndarray]:
    pose_cov, twist_cov = CHAIN_SOURCES[source]
    settings, state = _settings(mode), STATES[state_name]
    _, fix = cv.convert_odometry(settings, STAMP,
                                 _odometry(state, np.zeros(12), pose_cov, twist_cov))
    outs, _ = cv.convert_imu(settings, STAMP, _imu(state, np.zeros(9), (ZERO3,) * 3), True,
                             fix)
    sigma = np.zeros((21, 21))
    sigma[:6, :6], sigma[6:12, 6:12] = pose_cov, twist_cov
    jac = chain_jacobians(mode, state_name)[output]
    expected = jac @ sigma @ jac.T
    return expected, _imu_covariances(outs[output])


CHAIN_CASES = [(m, s, o, src) for m in MODES for s in STATES for o in OUTPUTS
               for src in CHAIN_SOURCES]


def _chain_id(case: tuple) -> str:
    m, s, o, src = case
    return f'{_mode_id(m)}-{s}-{o}-from_odometry_{src}'


# --- Sensor-framed Imus relative to the local-level axes at the body (REP 145) -------------
# The orientation q_b^ref about the ENU or NED axes at the fix, its psi (the _imu
# perturbation) about those axes, as its covariance is. The fix's position turns those axes
# (K C_e^n dr): into the ECI and fixed NED/ENU attitudes, and cancelling exactly against the
# local-level outputs' own turn, where the expected block is the finite differences' noise:
# attitudes read to ~1e-16 rad over 2 STEP_R, times the fix's 40 m, 2e-16 rad. Such blocks
# are allowed NOISE_PSI^2 (rad^2); a missed or doubled turn is K sigma_r ~ 5e-6 rad.
# The new modes, each a case of its own: per reference, the raw outputs and the kinematic
# ones (omega and f made the body's: the attitude and the fix's r and v, through gravity,
# its gradient, the Coriolis and transport terms, reach their covariances), and an
# ECEF-framed specific force (a_eb^e = f + g - 2 Omega v: the fix's r and v again).
NOISE_PSI = 1e-15
REFERENCES = ('enu', 'ned')
NEW_MODES = {
    **{f'sensor_{ref}': (False, (('imu_orientation_reference', ref),)) for ref in REFERENCES},
    **{f'sensor_{ref}_kinematic': (False, (('imu_orientation_reference', ref),
                                           ('imu_outputs', 'kinematic')))
       for ref in (*REFERENCES, 'ecef')},
    'ecef_specific_force': (True, (('imu_acceleration', 'specific_force'),)),
}


def _reference_case(mode: tuple[str, str, str], state_name: str, new_mode: str, output: str,
                    source: str) -> tuple[np.ndarray, np.ndarray]:
    ecef_framed, options = NEW_MODES[new_mode]
    return _imu_case(mode, state_name, ecef_framed, output, source, options)


def _reference_blocks_disagreeing(expected: np.ndarray, got: np.ndarray,
                                  pairs: list[tuple[int, int]]) -> list[str]:
    out = _blocks_disagreeing(expected, got, pairs)
    return [d for d, (a, b) in zip(out, pairs)
            if not np.linalg.norm(got[3 * a:3 * a + 3, 3 * b:3 * b + 3]
                                  - expected[3 * a:3 * a + 3, 3 * b:3 * b + 3])
            <= NOISE_PSI ** 2] if out else out


REFERENCE_CASES = [(m, s, new, o, src) for m in MODES for s in STATES for new in NEW_MODES
                   for o in OUTPUTS for src in IMU_SOURCES]


def _reference_id(case: tuple) -> str:
    m, s, new, o, src = case
    return f'{_mode_id(m)}-{s}-{new}-{o}-from_{src}'


@pytest.mark.parametrize('case', REFERENCE_CASES, ids=[_reference_id(c) for c in REFERENCE_CASES])
def test_reference_covariance_is_j_sigma_jt(case):
    expected, got = _reference_case(*case)
    np.testing.assert_array_equal(got, got.T)
    assert not _reference_blocks_disagreeing(expected, got, FIELD_PAIRS)


# --- The tests ---------------------------------------------------------------------------

# Per kind: the case function and the sub-blocks the message holds.
KINDS = {
    'odometry': (_odometry_case, ALL_PAIRS),
    'imu': (_imu_case, FIELD_PAIRS),
    'imu_through_fix': (_chain_case, FIELD_PAIRS),
}
CASES = [(kind, c) for kind, cases in (('odometry', ODOM_CASES), ('imu', IMU_CASES),
                                       ('imu_through_fix', CHAIN_CASES)) for c in cases]
IDS = {'odometry': _odom_id, 'imu': _imu_id, 'imu_through_fix': _chain_id}


@pytest.mark.parametrize('kind, case', CASES, ids=[f'{k}-{IDS[k](c)}' for k, c in CASES])
def test_covariance_is_j_sigma_jt(kind, case):
    case_fn, pairs = KINDS[kind]
    expected, got = case_fn(*case)
    np.testing.assert_array_equal(got, got.T)
    assert not _blocks_disagreeing(expected, got, pairs)


# --- NavSatFix in (-> */gnss) and out (Odometry -> fix) ------------------------------------
# A NavSatFix's covariance is in ENU metres at the fix. Its error x (ENU, m) moves the fix
# to the geodetic position of r + C_enu^e x, which fc.ecef2geodetic gives (degrees in the
# message); J is d(output r)/dx, and the */gnss pose covariance's position block is
# compared with J Sigma J^T. Out: an ECEF Odometry's r error dr moves its `fix` to a
# geodetic position whose ENU displacement at the base, C_e^enu (r(lat, lon, h) - r), is
# y; the fix's covariance is compared with J Sigma_r J^T. The step and tolerance are the
# position's above; the fix's degrees carry 1e-14 deg (1e-9 m) of rounding, 5e-11 of a
# 20 m difference.
GNSS_MODES = list(itertools.product(cv.NED_MODES, cv.ECI_MODELS))
C_NED_ENU = fc.frames.C_NED_ENU
NAVSATFIX_COV = _spd(_RNG, [3.0, 2.0, 5.0])   # ENU, m: a code-phase receiver


def _gnss_settings(mode: tuple[str, str]) -> cv.Settings:
    ned_mode, eci_model = mode
    return cv.Settings(**ORIGIN, t0=T0, ned_mode=ned_mode, eci_model=eci_model,
                       outputs=OUTPUTS, fix_output=True)


def _c_enu_e(r: np.ndarray) -> np.ndarray:
    lat, lon, _ = fc.ecef2geodetic(r)
    return fc.ned_dcm(float(lat), float(lon)).T @ C_NED_ENU


def _navsatfix_row(r: np.ndarray, cov: np.ndarray) -> np.ndarray:
    lat, lon, h = (float(c) for c in fc.ecef2geodetic(r))
    row = np.zeros(_pipeline.NAVSATFIX_SIZE)
    row[_pipeline.NAVSATFIX_LAT:_pipeline.NAVSATFIX_ALT + 1] = \
        math.degrees(lat), math.degrees(lon), h
    row[_pipeline.NAVSATFIX_COV:_pipeline.NAVSATFIX_COV + 9] = cov.ravel()
    row[_pipeline.NAVSATFIX_COV_TYPE] = 3
    return row


def _gnss_outputs(settings: cv.Settings, row: np.ndarray) -> dict[str, np.ndarray]:
    """Return per output the */gnss Odometry's numbers (ODOM_* layout) of one NavSatFix row."""
    stream = settings.stream(cv.Fix())
    result = stream.navsatfix(_cdr.encode_navsatfix(*STAMP, b'gps', row))
    assert not isinstance(result, int), result
    return {o: _cdr.decode_odometry(data)[5] for o, data in zip(settings.outputs, result.outputs)}


def _navsatfix_in_case(mode: tuple[str, str], state_name: str,
                       output: str) -> tuple[np.ndarray, np.ndarray]:
    settings, r = _gnss_settings(mode), STATES[state_name].r
    c = _c_enu_e(r)

    def f(x: np.ndarray) -> dict[str, list[np.ndarray]]:
        out = _gnss_outputs(settings, _navsatfix_row(r + c @ x, NAVSATFIX_COV))
        return {k: [o[_pipeline.ODOM_R:_pipeline.ODOM_R + 3]] for k, o in out.items()}

    j = _central_jacobian(f, np.full(3, STEP_R))[output]
    got = _gnss_outputs(settings, _navsatfix_row(r, NAVSATFIX_COV))[output]
    pose = got[_pipeline.ODOM_POSE_COV:_pipeline.ODOM_POSE_COV + 36].reshape(6, 6)
    return j @ NAVSATFIX_COV @ j.T, pose[:3, :3].copy()


def _fix_out(settings: cv.Settings, r: np.ndarray, pose_cov: np.ndarray) -> np.ndarray:
    """Return the `fix` NavSatFix's numbers (NAVSATFIX_* layout) of an ECEF Odometry at r."""
    stream = settings.stream(cv.Fix())
    row = np.zeros(_pipeline.ODOM_SIZE)
    row[:3] = r
    row[_pipeline.ODOM_Q] = 1.0
    row[_pipeline.ODOM_POSE_COV:_pipeline.ODOM_POSE_COV + 36] = pose_cov.ravel()
    assert not isinstance(stream.odometry(
        _cdr.encode_odometry(*STAMP, b'earth', b'base', row)), int)
    code, _, _, frame_id, nav = _cdr.decode_navsatfix(stream.navsatfix_out)
    assert code == _cdr.OK and frame_id == b'base'
    return nav


def _fix_out_case(mode: tuple[str, str], state_name: str) -> tuple[np.ndarray, np.ndarray]:
    settings, r = _gnss_settings(mode), STATES[state_name].r
    c_e_enu = _c_enu_e(r).T

    def f(x: np.ndarray) -> dict[str, list[np.ndarray]]:
        nav = _fix_out(settings, r + x, POSE_COV)
        lat, lon = (math.radians(nav[k]) for k in (_pipeline.NAVSATFIX_LAT,
                                                   _pipeline.NAVSATFIX_LON))
        moved = fc.geodetic2ecef(lat, lon, nav[_pipeline.NAVSATFIX_ALT])
        return {'fix': [c_e_enu @ (moved - r)]}

    j = _central_jacobian(f, np.full(3, STEP_R))['fix']
    nav = _fix_out(settings, r, POSE_COV)
    got = nav[_pipeline.NAVSATFIX_COV:_pipeline.NAVSATFIX_COV + 9].reshape(3, 3).copy()
    return j @ POSE_COV[:3, :3] @ j.T, got


GNSS_IN_CASES = list(itertools.product(GNSS_MODES, STATES, OUTPUTS))
GNSS_OUT_CASES = list(itertools.product(GNSS_MODES, STATES))


@pytest.mark.parametrize('mode, state_name, output', GNSS_IN_CASES,
                         ids=[f'{"-".join(m)}-{s}-{o}' for m, s, o in GNSS_IN_CASES])
def test_navsatfix_covariance_is_j_sigma_jt(mode, state_name, output):
    expected, got = _navsatfix_in_case(mode, state_name, output)
    np.testing.assert_array_equal(got, got.T)
    assert not _blocks_disagreeing(expected, got, [(0, 0)])


@pytest.mark.parametrize('mode, state_name', GNSS_OUT_CASES,
                         ids=[f'{"-".join(m)}-{s}' for m, s in GNSS_OUT_CASES])
def test_fix_covariance_is_j_sigma_jt(mode, state_name):
    expected, got = _fix_out_case(mode, state_name)
    np.testing.assert_array_equal(got, got.T)
    assert not _blocks_disagreeing(expected, got, [(0, 0)])
