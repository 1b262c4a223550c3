"""Every number printed in ../shared/seeds, reproduced by the math core.

Seed 000 is Groves' Example 2.4 (ECEF <-> ECI), seed 001 Example 2.5 (NED <-> ECEF), seed 002
a set of rotation problems. Each value is checked to the digits printed (half a unit of the
last digit, see printed.py); the few places where the seed itself computed from rounded
numbers or printed a typo say so beside the check.
"""

from __future__ import annotations

import math

import numpy as np
from printed import assert_printed
import pytest

import frame_converter as fc
from frame_converter.demo_tracking import tracking2enu, tracking_dcm_enu

OMEGA_IE = fc.WGS84.omega_ie
DT = 10000.0 - 0.0  # t - t0, seconds

# Example 2.4(a) inputs.
R_EB_E = np.array([4000000.0, 2900000.0, 4000000.0])   # m
V_EB_E = np.array([5.0, 5.0, 5.0])                     # m/s
A_EB_E = np.array([5.0, 0.0, 0.0])                     # m/s^2
W_EB_E = np.array([0.001, 0.0, 0.0])                   # rad/s


def test_earth_rate_prints_as_in_example_2_4():
    assert_printed([OMEGA_IE], ['7.29E-05'])


def test_example_2_4a_dcm_and_skew():
    c_e_i = fc.eci_dcm(DT)
    assert_printed(c_e_i, ['0.745699997', '-0.66628', '0',
                           '0.666281858', '0.7457', '0',
                           '0', '0', '1'])
    assert_printed(fc.skew([0.0, 0.0, OMEGA_IE]),
                   ['0', '-7.29E-05', '0', '7.29E-05', '0', '0', '0', '0', '0'])


def test_example_2_4a_position_velocity_acceleration_rate():
    assert_printed(fc.ecef2eci(R_EB_E, DT), ['1050582.602', '4827657.423', '4000000'])
    assert_printed(fc.ecef2eciv(R_EB_E, V_EB_E, DT), ['-351.64124', '83.66960078', '5'])
    assert_printed(fc.ecef2ecia(R_EB_E, V_EB_E, A_EB_E, DT),
                   ['3.721883887', '3.305796161', '0'])
    assert_printed(W_EB_E + [0.0, 0.0, OMEGA_IE], ['0.001', '0', '7.29E-05'])
    assert_printed(fc.ecef2eci_rate(W_EB_E, DT), ['0.0007457', '0.000666282', '7.29212E-05'])


def test_example_2_4b_dcm():
    assert_printed(fc.eci_dcm(DT).T, ['0.7457', '0.666282', '0',
                                      '-0.66628', '0.7457', '0',
                                      '0', '0', '1'])


def test_example_2_4b_from_full_precision_inputs():
    # The spreadsheet behind Example 2.4(b) carries 2.4(a)'s outputs at full precision and
    # prints them rounded; so do we.
    r_i = fc.ecef2eci(R_EB_E, DT)
    v_i = fc.ecef2eciv(R_EB_E, V_EB_E, DT)
    a_i = fc.ecef2ecia(R_EB_E, V_EB_E, A_EB_E, DT)
    w_i = fc.ecef2eci_rate(W_EB_E, DT)
    assert_printed(fc.eci2ecef(r_i, DT), ['4000000', '2900000', '4000000'])
    assert_printed(fc.eci2ecefv(r_i, v_i, DT), ['5', '5', '5'])
    assert_printed(fc.eci2ecefa(r_i, v_i, a_i, DT), ['5', '0', '0'])
    assert_printed(fc.eci2ecef_rate(w_i, DT), ['0.001', '0', '0'])
    assert_printed(w_i - [0.0, 0.0, OMEGA_IE], ['0.000746', '0.000666', '0.00E+00'])


def test_example_2_4b_from_printed_inputs():
    # The printed inputs are rounded (to 1 m, 1 mm/s, ...): the outputs then match within
    # the rounding carried through, which a rotation does not amplify (|C x| = |x|).
    r_i = np.array([1050583.0, 4827657.0, 4000000.0])
    v_i = np.array([-351.641, 83.6696, 5.0])
    a_i = np.array([3.721884, 3.305796, 0.0])
    w_i = np.array([0.000746, 0.000666, 7.29e-05])
    dr = 0.5 * math.sqrt(3.0)                       # m
    dv = 0.5e-3 * math.sqrt(3.0) + OMEGA_IE * dr    # m/s
    da = 0.5e-6 * math.sqrt(3.0) + 2 * OMEGA_IE * dv + OMEGA_IE ** 2 * dr   # m/s^2
    assert_printed(fc.eci2ecef(r_i, DT), ['4000000', '2900000', '4000000'], extra=dr)
    assert_printed(fc.eci2ecefv(r_i, v_i, DT), ['5', '5', '5'], extra=dv)
    assert_printed(fc.eci2ecefa(r_i, v_i, a_i, DT), ['5', '0', '0'], extra=da)
    assert_printed(fc.eci2ecef_rate(w_i, DT), ['0.001', '0', '0'])


def test_example_2_4_attitude_composes_with_the_frame_rotation():
    c_b_e = fc.euler2dcm(0.1, -0.2, 0.3)
    c_b_i = fc.ecef2eci_attitude(c_b_e, DT)
    np.testing.assert_allclose(c_b_i, fc.eci_dcm(DT) @ c_b_e, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fc.eci2ecef_attitude(c_b_i, DT), c_b_e, rtol=0, atol=1e-15)


# Example 2.5(a) inputs: L_b = lambda_b = 45 deg, h_b = 0.
LAT = LON = math.radians(45.0)
H = 0.0
V_EB_N = np.array([5.0, 5.0, 5.0])        # m/s
A_EB_N = np.array([5.0, 0.0, 0.0])        # m/s^2
W_NB_N = np.array([0.001, 0.0, 0.0])      # rad/s


def test_example_2_5a_dcm_and_vectors():
    assert_printed(fc.ned_dcm(LAT, LON).T, ['-0.5', '-0.70711', '-0.5',
                                            '-0.5', '0.707107', '-0.5',
                                            '0.707106781', '0', '-0.70711'])
    v_e = fc.ned2ecefv(V_EB_N, LAT, LON)
    # The third component is exactly zero; the spreadsheet printed its rounding residue,
    # 4.44089E-16 (2 ulp of 5.0): we accept a few ulp of the inputs' magnitude.
    assert_printed(v_e[:2], ['-8.53553391', '-1.46446609'])
    assert abs(v_e[2]) <= 8 * np.spacing(10.0)
    assert_printed(fc.ned2ecefv(A_EB_N, LAT, LON), ['-2.5', '-2.5', '3.535533906'])


def test_example_2_5_radii_and_transport_rate():
    r_n, r_e = fc.radii_of_curvature(LAT)
    assert_printed([r_e, r_n], ['6.39E+06', '6.37E+06'])
    w_en = fc.transport_rate(V_EB_N, LAT, H)
    assert_printed(w_en, ['7.83E-07', '-7.85E-07', '-7.83E-07'])


def test_example_2_5a_angular_rate():
    w_en = fc.transport_rate(V_EB_N, LAT, H)
    w_eb_e = fc.ned2ecef_rate(W_NB_N, LAT, LON, w_en)
    assert_printed(w_eb_e, ['-0.00049944', '-0.00050056', '0.000708214'])


def test_example_2_5b_chained_from_2_5a():
    v_e = fc.ned2ecefv(V_EB_N, LAT, LON)
    a_e = fc.ned2ecefv(A_EB_N, LAT, LON)
    w_en = fc.transport_rate(V_EB_N, LAT, H)
    w_eb_e = fc.ned2ecef_rate(W_NB_N, LAT, LON, w_en)

    assert_printed(fc.ned_dcm(LAT, LON), ['-0.5', '-0.5', '0.707107',
                                          '-0.70710678', '0.707107', '0',
                                          '-0.5', '-0.5', '-0.70711'])
    v_n = fc.ecef2nedv(v_e, LAT, LON)
    assert_printed(v_n, ['5', '5', '5'])
    assert_printed(fc.ecef2nedv(a_e, LAT, LON), ['5', '0', '0'])
    # omega_en^n is recomputed from the NED velocity, as Example 2.5(b) does.
    w_en_b = fc.transport_rate(v_n, LAT, H)
    assert_printed(w_en_b, ['7.83E-07', '-7.85E-07', '-7.83E-07'])
    w_nb_n = fc.ecef2ned_rate(w_eb_e, LAT, LON, w_en_b)
    assert_printed(w_nb_n[:1], ['0.001'])
    # Printed as 5.72806E-20 and 2.13876E-20: rounding residues of an exact zero, a few ulp
    # of the 1e-3 rad/s magnitudes combined; we bound them by the same few ulp.
    assert np.all(np.abs(w_nb_n[1:]) <= 8 * np.spacing(1e-3))


# Seed 002. Problem 2: the e -> u -> q frames by elementary rotations, printed to two decimals.
THETA2 = math.radians(25.0)
PHI2 = math.radians(40.0)
BETA2 = math.radians(30.0)


def c_e_u() -> np.ndarray:
    # "theta = 25 deg rather than 115 deg": the turn about e3 is 90 + 25 degrees; the turn
    # about c2 is by -phi (the seed's matrix has +sin(phi) in row 1, column 3).
    return fc.compose_rotations([(3, math.radians(90.0) + THETA2), (2, -PHI2)])


def c_e_q() -> np.ndarray:
    return fc.compose_rotations([(3, math.radians(90.0) + THETA2), (2, -PHI2), (1, BETA2)])


def test_seed002_problem2_part1_symbolic():
    t, p = THETA2, PHI2
    symbolic = np.array([
        [-math.cos(p) * math.sin(t), math.cos(p) * math.cos(t), math.sin(p)],
        [-math.cos(t), -math.sin(t), 0.0],
        [math.sin(p) * math.sin(t), -math.sin(p) * math.cos(t), math.cos(p)]])
    np.testing.assert_allclose(c_e_u(), symbolic, rtol=0, atol=1e-15)


def test_seed002_problem2_part1_numbers():
    # Erratum: part 1 prints -.27 for element (3, 1), which its own symbolic matrix
    # (sin phi sin theta > 0) and part 2's reprint give as +.27; part 2's reprint in turn has
    # -.77 for element (3, 3), printed .77 in part 1. We check the consistent signs.
    assert_printed(c_e_u(), ['-.32', '.69', '.64',
                             '-.91', '-.42', '0',
                             '.27', '-.58', '.77'])


def test_seed002_problem2_part2():
    # The seed multiplied by its two-digit e -> u matrix: each entry then carries up to
    # 0.005 times the row sum of |R1| on top of its own rounding.
    r1 = fc.rot1(BETA2)
    np.testing.assert_allclose(r1, [[1, 0, 0], [0, math.cos(BETA2), math.sin(BETA2)],
                                    [0, -math.sin(BETA2), math.cos(BETA2)]], atol=1e-16)
    carried = 0.005 * np.abs(r1).sum(axis=1)
    printed_rows = [['-.32', '.69', '.64'], ['-.65', '-.65', '.38'], ['.69', '-.29', '.67']]
    for row, texts, extra in zip(c_e_q(), printed_rows, carried):
        assert_printed(row, texts, extra=extra)


def test_seed002_problem3a():
    r_e = np.array([0.5, -1.3, -0.5])   # cm, e components
    # Computed by the seed with the two-digit e -> q matrix: 0.005 * sum |r| carried.
    assert_printed(c_e_q() @ r_e, ['-1.38', '.33', '.39'], extra=0.005 * np.abs(r_e).sum())


def test_seed002_problem3b():
    w_u = np.array([13.1, 5.5, -2.4])   # 1/s, u components
    assert_printed(fc.rot1(BETA2) @ w_u, ['13.1', '3.56', '-4.83'])


def test_seed002_problem4a():
    r_u = np.array([2.5e3, 10.4e3, -1.1e3])   # km, u components
    # Erratum: the seed prints the second component as -2.0 x 10^4; its own matrix row
    # (.69, -.42, -.58) gives 1725 - 4368 + 638 = -2005 km, i.e. -0.20 x 10^4 (a slipped
    # decimal point). We check the value the seed's arithmetic gives.
    assert_printed(c_e_u().T @ r_u, ['-1.05E+4', '-0.20E+4', '.08E+4'])


def test_seed002_problem4b():
    w_q = np.array([3.1, -9.9, 3.1])   # 1/s, q components
    # Two-digit e -> q matrix again; the text prints the second component as 7.71, the
    # matrix as 7.70: both hold within the rounding carried.
    extra = 0.005 * np.abs(w_q).sum()
    w_e = c_e_q().T @ w_q
    assert_printed(w_e, ['7.61', '7.70', '.24'], extra=extra)
    assert_printed(w_e[1:2], ['7.71'], extra=extra)


# Seed 002 Problem 1: the b basis tracks a satellite at range d along b1.
def seed_b_to_enu(t: float) -> np.ndarray:
    """Return the seed's MATLAB trans_b_enu, transcribed."""
    phi = math.radians(75.0 - 1.5 * t)
    theta = math.radians(80.0 + 0.75 * t)
    return np.array([
        [-math.cos(theta) * math.sin(phi), math.cos(theta) * math.cos(phi), math.sin(theta)],
        [math.sin(theta) * math.sin(phi), -math.sin(theta) * math.cos(phi), math.cos(theta)],
        [math.cos(phi), math.sin(phi), 0.0]])


@pytest.mark.parametrize('t', [0.0, 30.0, 60.0])
def test_seed002_problem1_enu(t):
    phi = math.radians(75.0 - 1.5 * t)
    theta = math.radians(80.0 + 0.75 * t)
    d = 8000.0 + 10.0 * t   # km
    np.testing.assert_allclose(tracking_dcm_enu(phi, theta), seed_b_to_enu(t),
                               rtol=0, atol=1e-15)
    enu = tracking2enu(d, phi, theta)
    np.testing.assert_allclose(enu, seed_b_to_enu(t) @ [d, 0.0, 0.0], rtol=0, atol=1e-9)  # km
    # The same line of sight from its azimuth and elevation, the usual radar angles.
    az, el = theta - math.pi / 2, math.pi / 2 - phi
    np.testing.assert_allclose(
        enu, d * np.array([math.cos(el) * math.sin(az), math.cos(el) * math.cos(az),
                           math.sin(el)]), rtol=0, atol=1e-9)   # km


def test_seed002_problem1_values_at_t0():
    # Worked by hand: E = -8000 cos 80 sin 75, N = 8000 sin 80 sin 75, U = 8000 cos 75 (km).
    enu = tracking2enu(8000.0, math.radians(75.0), math.radians(80.0))
    assert_printed(enu, ['-1341.850', '7610.010', '2070.552'])


def test_seed002_problem1_batch_over_the_track():
    t = np.arange(0.0, 60.0 + 1e-9, 0.01)
    enu = tracking2enu(8000.0 + 10.0 * t, np.radians(75.0 - 1.5 * t),
                       np.radians(80.0 + 0.75 * t))
    expected = np.array([seed_b_to_enu(ti)[:, 0] * (8000.0 + 10.0 * ti) for ti in t[::500]])
    np.testing.assert_allclose(enu[::500], expected, rtol=0, atol=1e-9)   # km
