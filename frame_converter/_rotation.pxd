# cython: language_level=3, cdivision=True
"""Rotations, per state: elementary rotations, DCMs and Hamilton quaternions (w, x, y, z),
Groves section 2.2. Matrices are row-major 3x3.
"""

from libc.math cimport cos, fabs, sin, sqrt

from ._linalg cimport eye3


cdef inline void elementary_1(double angle, int axis, double* out) noexcept nogil:
    # Frame rotation about axis 1, 2 or 3: C_old^new of the frame turned by `angle`,
    # R1 = [[1, 0, 0], [0, c, s], [0, -s, c]] and likewise (Groves section 2.2.1).
    elementary_cs(cos(angle), sin(angle), axis, out)


cdef inline void elementary_cs(double c, double s, int axis, double* out) noexcept nogil:
    # elementary_1 of the angle whose cosine and sine are c, s.
    # (i, j): the two axes the rotation mixes, in right-handed order after `axis`.
    cdef int i = axis % 3, j = (axis + 1) % 3
    eye3(out)
    out[3 * i + i] = c
    out[3 * j + j] = c
    out[3 * i + j] = s
    out[3 * j + i] = -s


cdef inline void quat2dcm_1(const double* q, double* out) noexcept nogil:
    # C_b^a of the unit Hamilton quaternion q_b^a = (w, x, y, z), Groves section 2.2.3.
    cdef double w = q[0], x = q[1], y = q[2], z = q[3]
    out[0] = w * w + x * x - y * y - z * z
    out[1] = 2.0 * (x * y - w * z)
    out[2] = 2.0 * (x * z + w * y)
    out[3] = 2.0 * (x * y + w * z)
    out[4] = w * w - x * x + y * y - z * z
    out[5] = 2.0 * (y * z - w * x)
    out[6] = 2.0 * (x * z - w * y)
    out[7] = 2.0 * (y * z + w * x)
    out[8] = w * w - x * x - y * y + z * z


cdef inline void dcm2quat_1(const double* c, double* q) noexcept nogil:
    # Shepperd's form of Groves section 2.2.3: the component of largest magnitude comes
    # from the diagonal (4 q_k^2 = 1 +- traces), the others from the off-diagonal pairs,
    # which keeps full precision near 180 degrees, where w -> 0. Row k of 4 q q^T is
    # 4 q_k q; normalising it gives q, and the sign makes w >= 0.
    cdef double t[4]
    cdef double row[4]
    cdef double d32 = c[7] - c[5], d13 = c[2] - c[6], d21 = c[3] - c[1]
    cdef double s21 = c[3] + c[1], s13 = c[2] + c[6], s32 = c[7] + c[5]
    cdef int k, best = 0
    t[0] = 1.0 + c[0] + c[4] + c[8]
    t[1] = 1.0 + c[0] - c[4] - c[8]
    t[2] = 1.0 - c[0] + c[4] - c[8]
    t[3] = 1.0 - c[0] - c[4] + c[8]
    for k in range(1, 4):
        if t[k] > t[best]:
            best = k
    if best == 0:
        row[0] = t[0]; row[1] = d32; row[2] = d13; row[3] = d21
    elif best == 1:
        row[0] = d32; row[1] = t[1]; row[2] = s21; row[3] = s13
    elif best == 2:
        row[0] = d13; row[1] = s21; row[2] = t[2]; row[3] = s32
    else:
        row[0] = d21; row[1] = s13; row[2] = s32; row[3] = t[3]
    cdef double scale = 1.0 / sqrt(row[0] * row[0] + row[1] * row[1] + row[2] * row[2]
                                   + row[3] * row[3])
    if row[0] < 0.0:
        scale = -scale
    for k in range(4):
        q[k] = row[k] * scale


cdef inline double normalize_1(double* q) noexcept nogil:
    # q / |q| in place; returns | |q| - 1 |, which the callers hold against a tolerance.
    cdef double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    cdef int k
    if n > 0.0:
        for k in range(4):
            q[k] = q[k] / n
    return fabs(n - 1.0)
