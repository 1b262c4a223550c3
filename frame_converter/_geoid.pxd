# cython: language_level=3, cdivision=True
"""The geoid of the compiled core: EGM96's height N above the WGS-84 ellipsoid, from a grid.

The grid is a regular one in latitude and longitude (EGM96 at every 5 arc-minutes, as
GeographicLib's egm96-5: frame_converter/data, with its provenance), read by bicubic
Catmull-Rom interpolation on the 4 x 4 nodes around the point, which passes through every
node and has a continuous slope; bilinear interpolation errs by up to 0.12 m on this grid
(Hawaii), the cubic by 6 mm at GeographicLib's 200 exact test heights. A height above mean
sea level H is then h - N (h above the ellipsoid), to the model's own accuracy.

Units: radians, metres. Every function is inline and nogil.
"""

from libc.math cimport floor, fmod


# A grid as geoid_height_1 reads it (see there), for code that carries one.
cdef struct Geoid:
    const float* grid
    Py_ssize_t nlat
    Py_ssize_t nlon
    double lat0
    double lon0
    double step


cdef inline void catmull_rom_weights(double t, double* w) noexcept nogil:
    # The weights of the nodes at -1, 0, 1 and 2 for a point at t in [0, 1).
    cdef double t2 = t * t, t3 = t2 * t
    w[0] = 0.5 * (-t3 + 2.0 * t2 - t)
    w[1] = 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0)
    w[2] = 0.5 * (-3.0 * t3 + 4.0 * t2 + t)
    w[3] = 0.5 * (t3 - t2)


cdef inline double geoid_height_1(const float* grid, Py_ssize_t nlat, Py_ssize_t nlon,
                                  double lat0, double lon0, double step, double lat,
                                  double lon) noexcept nogil:
    # N (m) at geodetic latitude and longitude (rad). grid[i * nlon + j] is N at latitude
    # lat0 + i step and longitude lon0 + j step; its last column repeats the first (the
    # longitudes span one turn in nlon - 1 steps). Latitudes beyond the grid take its
    # edge rows, longitudes wrap; a NaN gives NaN.
    cdef Py_ssize_t period = nlon - 1, i0, j0, a, b, i, j
    cdef double fi = (lat - lat0) / step, fj = fmod((lon - lon0) / step, <double>period)
    cdef double wi[4]
    cdef double wj[4]
    cdef double row, out = 0.0
    if fi != fi or fj != fj:
        return fi + fj
    if fj < 0.0:
        fj = fj + period
    if fi < 0.0:
        fi = 0.0
    elif fi > nlat - 1:
        fi = nlat - 1
    i0 = <Py_ssize_t>floor(fi)
    if i0 > nlat - 2:
        i0 = nlat - 2
    j0 = <Py_ssize_t>floor(fj)
    if j0 > period - 1:
        j0 = period - 1
    catmull_rom_weights(fi - i0, wi)
    catmull_rom_weights(fj - j0, wj)
    for a in range(4):
        i = i0 - 1 + a
        if i < 0:
            i = 0
        elif i > nlat - 1:
            i = nlat - 1
        row = 0.0
        for b in range(4):
            j = (j0 - 1 + b + period) % period
            row = row + wj[b] * grid[i * nlon + j]
        out = out + wi[a] * row
    return out


cdef inline double geoid_at(const Geoid* g, double lat, double lon) noexcept nogil:
    # N (m) at latitude and longitude (rad) on the grid `g`; 0 with no grid (NULL): the
    # heights are then the ellipsoid's.
    if g == NULL:
        return 0.0
    return geoid_height_1(g.grid, g.nlat, g.nlon, g.lat0, g.lon0, g.step, lat, lon)
