# rosdep keys that frame_converter's package.xml uses and rosdistro's rosdep database
# (rosdep/base.yaml, rosdep/python.yaml; checked against the snapshot of 2026-08-22) does not
# define. Add this file as a rosdep source once, from the workspace root, then update:
#   echo "yaml file://$PWD/src/frame_converter/rosdep/frame_converter.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-frame-converter.list
#   rosdep update
# Where the distribution has no package, pip installs the PyPI one.

# pyerfa (the IAU SOFA routines, `import erfa`), for eci_model gcrs.
python3-erfa:
  debian:
    bookworm: [python3-erfa]
    trixie: [python3-erfa]
    '*':
      pip:
        packages: [pyerfa]
  ubuntu:
    jammy: [python3-erfa]
    noble: [python3-erfa]
    '*':
      pip:
        packages: [pyerfa]
  fedora:
    pip:
      packages: [pyerfa]
  osx:
    pip:
      packages: [pyerfa]

# The `mcap` package of PyPI (mcap.reader, mcap.writer), for the tests of convert_bag's MCAP.
# No distribution packages it: pip on every platform.
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  osx:
    pip:
      packages: [mcap]

# Dask (`dask`, `distributed` of PyPI), for convert_bag over many bags (frame_converter.fleet).
# pip on every platform: the client, the scheduler and every worker must run one version,
# requirements.txt's, which the distributions' packages (years older, where any) are not.
python3-dask-pip:
  debian:
    pip:
      packages: [dask]
  ubuntu:
    pip:
      packages: [dask]
  fedora:
    pip:
      packages: [dask]
  osx:
    pip:
      packages: [dask]
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]
  fedora:
    pip:
      packages: [distributed]
  osx:
    pip:
      packages: [distributed]

# A C compiler for the compiled core (Cython's output); ros-dev-tools brings it too.
build-essential:
  debian: [build-essential]
  ubuntu: [build-essential]

# apsw, the SQLite binding rosbags reads rosbag2 SQLite with (PyPI's, as rosbags is), for
# convert_bag's salvage of a damaged SQLite bag. pip on every platform.
python3-apsw-pip:
  debian:
    pip:
      packages: [apsw]
  ubuntu:
    pip:
      packages: [apsw]
  fedora:
    pip:
      packages: [apsw]
  osx:
    pip:
      packages: [apsw]
