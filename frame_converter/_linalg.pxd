# cython: language_level=3, cdivision=True
"""Small dense linear algebra for the compiled core: 3-vectors, 3x3 and k x k matrices.

Matrices are row-major C arrays (m[3 * i + j] is row i, column j), as numpy's C order, so a
kernel reads a state's (3, 3) block of a batch in place. Every helper is inline and nogil,
and none allocates: the caller owns each output, which must not alias an input unless the
helper says it may.
"""

cdef inline double dot3(const double* a, const double* b) noexcept nogil:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


cdef inline void copy(const double* a, double* out, int n) noexcept nogil:
    cdef int i
    for i in range(n):
        out[i] = a[i]


cdef inline void add3(const double* a, const double* b, double* out) noexcept nogil:
    # out may alias a or b: each element is read before it is written.
    out[0] = a[0] + b[0]
    out[1] = a[1] + b[1]
    out[2] = a[2] + b[2]


cdef inline void sub3(const double* a, const double* b, double* out) noexcept nogil:
    out[0] = a[0] - b[0]
    out[1] = a[1] - b[1]
    out[2] = a[2] - b[2]


cdef inline void skew3(const double* v, double* out) noexcept nogil:
    # [v x], Groves section 2.3.1: [v x] u = v x u.
    out[0] = 0.0
    out[1] = -v[2]
    out[2] = v[1]
    out[3] = v[2]
    out[4] = 0.0
    out[5] = -v[0]
    out[6] = -v[1]
    out[7] = v[0]
    out[8] = 0.0


cdef inline void eye3(double* out) noexcept nogil:
    cdef int i
    for i in range(9):
        out[i] = 0.0
    out[0] = 1.0
    out[4] = 1.0
    out[8] = 1.0


cdef inline void mat3_vec(const double* m, const double* v, double* out) noexcept nogil:
    # out = M v; out must not alias v.
    out[0] = m[0] * v[0] + m[1] * v[1] + m[2] * v[2]
    out[1] = m[3] * v[0] + m[4] * v[1] + m[5] * v[2]
    out[2] = m[6] * v[0] + m[7] * v[1] + m[8] * v[2]


cdef inline void mat3t_vec(const double* m, const double* v, double* out) noexcept nogil:
    # out = M^T v; out must not alias v.
    out[0] = m[0] * v[0] + m[3] * v[1] + m[6] * v[2]
    out[1] = m[1] * v[0] + m[4] * v[1] + m[7] * v[2]
    out[2] = m[2] * v[0] + m[5] * v[1] + m[8] * v[2]


cdef inline void mul_3xn(const double* a, const double* b, int n, double* out) noexcept nogil:
    # out = A B for a 3x3 A and a 3xn B (row-major); out must alias neither.
    cdef int i, j
    for i in range(3):
        for j in range(n):
            out[n * i + j] = (a[3 * i] * b[j] + a[3 * i + 1] * b[n + j]
                              + a[3 * i + 2] * b[2 * n + j])


cdef inline void mat3_mul(const double* a, const double* b, double* out) noexcept nogil:
    # out = A B; out must alias neither.
    mul_3xn(a, b, 3, out)


cdef inline void mat3t_mul(const double* a, const double* b, double* out) noexcept nogil:
    # out = A^T B; out must alias neither.
    cdef int i, j
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = a[i] * b[j] + a[3 + i] * b[3 + j] + a[6 + i] * b[6 + j]


cdef inline void mat3_mult(const double* a, const double* b, double* out) noexcept nogil:
    # out = A B^T; out must alias neither.
    cdef int i, j
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = (a[3 * i] * b[3 * j] + a[3 * i + 1] * b[3 * j + 1]
                              + a[3 * i + 2] * b[3 * j + 2])


cdef inline void transpose3(const double* a, double* out) noexcept nogil:
    cdef int i, j
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = a[3 * j + i]


cdef inline void congruence(const double* j, const double* c, int m, int k, double* tmp,
                            double* out) noexcept nogil:
    # out = sym(J C J^T) for an m x k J and a k x k C (m, k <= 6), sym(A) = (A + A^T) / 2,
    # exactly symmetric since + commutes; tmp holds m * k doubles. out must not alias j
    # or c.
    cdef int a, b, i
    cdef double s
    for a in range(m):            # tmp = J C
        for b in range(k):
            s = 0.0
            for i in range(k):
                s = s + j[k * a + i] * c[k * i + b]
            tmp[k * a + b] = s
    for a in range(m):            # out = tmp J^T
        for b in range(m):
            s = 0.0
            for i in range(k):
                s = s + tmp[k * a + i] * j[k * b + i]
            out[m * a + b] = s
    for a in range(m):
        for b in range(a + 1, m):
            s = 0.5 * (out[m * a + b] + out[m * b + a])
            out[m * a + b] = s
            out[m * b + a] = s


cdef inline void block_diag(const double* upper, const double* lower, double* out) noexcept nogil:
    # The 6x6 diag(U, L) of two 3x3 blocks, row-major.
    cdef int i, j
    for i in range(36):
        out[i] = 0.0
    for i in range(3):
        for j in range(3):
            out[6 * i + j] = upper[3 * i + j]
            out[6 * (i + 3) + j + 3] = lower[3 * i + j]


cdef inline void get_block(const double* m6, int row, int col, double* out) noexcept nogil:
    # The 3x3 block of a 6x6 matrix starting at (row, col).
    cdef int i, j
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = m6[6 * (row + i) + col + j]


cdef inline void set_block(double* m6, int row, int col, const double* b) noexcept nogil:
    cdef int i, j
    for i in range(3):
        for j in range(3):
            m6[6 * (row + i) + col + j] = b[3 * i + j]


cdef inline double nan_sum(const double* a, Py_ssize_t n) noexcept nogil:
    # sum of (x - x): 0 for finite x, NaN once any x is NaN or infinite. No branch, so a
    # batch loop accumulates it over the whole batch in the same pass as its kernel.
    cdef Py_ssize_t i
    cdef double s = 0.0
    for i in range(n):
        s = s + (a[i] - a[i])
    return s


cdef inline bint finite_all(const double* a, Py_ssize_t n) noexcept nogil:
    return nan_sum(a, n) == 0.0


cdef inline Py_ssize_t first_bad(const double* a, Py_ssize_t n, Py_ssize_t width,
                                 Py_ssize_t stride) noexcept nogil:
    # The failure path of a batch whose nan_sum is not 0: the first state (of n, `width`
    # numbers every `stride`) not finite, or -1.
    cdef Py_ssize_t i
    for i in range(n):
        if not finite_all(a + i * stride, width):
            return i
    return -1
