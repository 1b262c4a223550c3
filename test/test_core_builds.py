"""The compiled core's two builds (_core, and _core_avx2 where the processor runs AVX2).

One source compiled twice (setup.py): frame_converter._compiled picks the AVX2 build where
it runs, FRAME_CONVERTER_CORE=baseline the other. Every result must be the same bits, so
that where a conversion runs never changes what it gives.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from frame_converter import _core

ROOT = Path(__file__).resolve().parents[1]

# The batch API over 20,003 random states (helpers.random_states: worldwide, at the poles
# and across the antimeridian, from 10 km below the ellipsoid to 40,000 km above it; a
# block of the loops and a tail), each result saved as an array.
BATTERY = """
import sys
import numpy as np
import frame_converter as fc
from frame_converter import _compiled
from helpers import random_states
rng = np.random.default_rng(7)
n = 20_003
s = random_states(rng, n)
r, v, a, w, c, dt, lat, lon, h = (s[k] for k in ('r', 'v', 'a', 'w', 'c', 'dt', 'lat', 'lon',
                                                 'h'))
cov = rng.normal(size=(n, 6, 6))
cov = cov @ cov.transpose(0, 2, 1)
jac = rng.normal(size=(n, 6, 6))
away = np.abs(lat) < np.radians(89.0)
out = {
    'geodetic2ecef': r,
    'ecef2geodetic': np.stack(fc.ecef2geodetic(r)),
    'radii': np.stack(fc.radii_of_curvature(lat)),
    'ecef2ned': fc.ecef2ned(r, 0.7, -1.2, 50.0),
    'ned2ecef': fc.ned2ecef(r * 1e-3, 0.7, -1.2, 50.0),
    'ecef2nedv': fc.ecef2nedv(v, lat, lon),
    'ecef2ned_attitude': fc.ecef2ned_attitude(c, lat, lon),
    'ecef2ned_rate': fc.ecef2ned_rate(w, lat, lon),
    'transport_rate': fc.transport_rate(v[away], lat[away], h[away]),   # undefined at a pole
    'kinematics': np.concatenate([x.reshape(n, -1)
                                  for x in fc.ecef2eci_kinematics(r, v, a, w, c, dt)], 1),
    'eci2ecef': fc.eci2ecef(r, dt),
    'dcm2euler': np.stack(fc.dcm2euler(c)),
    'euler2dcm': fc.euler2dcm(lat, lon, h * 1e-7),
    'dcm2quat': fc.dcm2quat(c),
    'gravity_ecef': fc.gravity_ecef(r),
    'gravity_ned': fc.gravity_ned(lat, np.minimum(h, 1e5)),
    'geoid_height': fc.geoid_height(lat, lon),
    'propagate_covariance': fc.propagate_covariance(jac, cov),
    'rotate_covariance': fc.rotate_covariance(c, cov[:, :3, :3]),
}
np.savez(sys.argv[1], build=_compiled.core.__name__, **out)
"""


def battery(tmp_path: Path, **env: str) -> dict[str, np.ndarray]:
    path = tmp_path / f'{len(list(tmp_path.iterdir()))}.npz'
    paths = os.pathsep.join([str(ROOT), str(ROOT / 'test')])
    subprocess.run([sys.executable, '-c', BATTERY, str(path)], cwd=ROOT, check=True,
                   env={**os.environ, 'PYTHONPATH': paths, **env}, timeout=120)
    with np.load(path) as saved:
        return {name: saved[name] for name in saved.files}


@pytest.mark.skipif(not _core.has_avx2(), reason='this processor does not run AVX2')
def test_the_avx2_build_gives_the_baseline_builds_bits(tmp_path):
    avx2 = battery(tmp_path)
    baseline = battery(tmp_path, FRAME_CONVERTER_CORE='baseline')
    assert str(avx2.pop('build')) == 'frame_converter._core_avx2'
    assert str(baseline.pop('build')) == 'frame_converter._core'
    assert avx2.keys() == baseline.keys()
    for name, result in avx2.items():
        assert result.shape == baseline[name].shape and np.isfinite(result).all(), name
        # Bits, NaN-free: the same IEEE operations in the same order, 4 a vector or 2.
        assert result.tobytes() == baseline[name].tobytes(), name
