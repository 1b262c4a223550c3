from glob import glob
import os
import platform
import sys

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

package_name = 'frame_converter'

try:
    from Cython.Build import cythonize
    import numpy  # noqa: F401  (the core's buffers are numpy arrays at run time)
except ImportError as exc:   # one clear word at build time, not an ImportError at run time
    sys.exit(f'frame_converter: building the compiled core needs Cython (>= 3.0) and a C '
             f'compiler: {exc}. Install Cython (pip install Cython, or apt install '
             f'cython3) and gcc.')



class BuildCore(build_ext):
    """build_ext that names the missing C compiler instead of a compiler's traceback."""

    def finalize_options(self):
        super().finalize_options()
        if self.parallel is None:   # the extensions compiled side by side, a process a CPU
            self.parallel = True

    def run(self):
        try:
            super().run()
        except Exception as exc:   # distutils' CompileError, LinkError, or no compiler
            sys.exit(f'frame_converter: compiling the core (frame_converter/_core.pyx, '
                     f'_state.pyx, _pipeline.pyx, _cdr.pyx) failed: {exc}. It needs a C '
                     f'compiler (gcc or clang: apt install build-essential) and the Python '
                     f'headers (python3-dev).')


# -fno-math-errno: errno is never read, so sqrt and friends compile to one instruction.
# -fno-trapping-math: no FP exception is ever unmasked, so the compiler may compute both
# sides of a select (the branch-free kernels' loops vectorise); it changes no result, as
# it allows no reassociation or contraction (not -ffast-math, which would).
COMPILE_ARGS = ['-O3', '-fno-math-errno', '-fno-trapping-math']


def rcl_prefix():
    """The prefix whose include/ has rcl's headers: this Python's (the ROS wheels'), or a
    ROS install's on AMENT_PREFIX_PATH; None without one.

    The venv is found from the interpreter's path too: colcon's build sets sys.prefix to
    the package's install prefix.
    """
    prefixes = [sys.prefix, os.path.dirname(os.path.dirname(sys.executable)),
                *os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)]
    for prefix in filter(None, prefixes):
        if os.path.exists(os.path.join(prefix, 'include', 'rcl', 'rcl', 'rcl.h')):
            return prefix
    return None


def plane_extension(prefix):
    """The node's data plane on rcl (_plane.pyx): every package's headers under prefix."""
    return Extension(f'{package_name}._plane', [f'{package_name}/_plane.pyx'],
                     include_dirs=sorted(glob(os.path.join(prefix, 'include', '*', ''))),
                     library_dirs=[os.path.join(prefix, 'lib')],
                     libraries=['rcl', 'rmw', 'rcutils'], extra_compile_args=COMPILE_ARGS)


core = [Extension(f'{package_name}.{name}', [f'{package_name}/{name}.pyx'],
                  extra_compile_args=COMPILE_ARGS)
        for name in ('_core', '_state', '_pipeline', '_cdr')]
# The batch loops again for processors with AVX2 (frame_converter/_compiled.py chooses at
# import): 4 doubles a vector instead of x86-64's 2. -ffp-contract=off: no fused multiply
# and add, whatever the compiler's default, so every result is the baseline's bits.
if platform.machine() in ('x86_64', 'AMD64'):
    core.append(Extension(f'{package_name}._core_avx2', [f'{package_name}/_core_avx2.pyx'],
                          extra_compile_args=[*COMPILE_ARGS, '-mavx2', '-ffp-contract=off']))
RCL_PREFIX = rcl_prefix()
if RCL_PREFIX is None:   # the node says at start that it runs on rclpy's path only
    print('frame_converter: no rcl headers (include/rcl/rcl/rcl.h) in this Python or on '
          'AMENT_PREFIX_PATH: the data plane (_plane.pyx) is not built', file=sys.stderr)
extensions = cythonize(
    core + ([plane_extension(RCL_PREFIX)] if RCL_PREFIX else []),
    compiler_directives={'language_level': 3}, quiet=True, nthreads=os.cpu_count() or 1)

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    ext_modules=extensions,
    cmdclass={'build_ext': BuildCore},
    # The core's sources beside it: its kernels (.pxd) for whoever cimports them.
    package_data={package_name: ['*.pyx', '*.pxd', '*.pyi', 'data/*.npz']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='frame_converter maintainers',
    maintainer_email='maintainers@frame-converter.example.com',
    description='ECEF Odometry and Imu republished in ECI and local NED/ENU frames.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    # The node's executable is a script of its own (see it for why); both are installed in
    # lib/frame_converter (setup.cfg), where `ros2 run` looks.
    scripts=['scripts/frame_converter'],
    entry_points={
        'console_scripts': [
            'convert_bag = frame_converter.bag:main',
        ],
    },
)
