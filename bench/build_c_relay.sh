#!/bin/sh
# Build bench/c_relay (the relay in C on rcl, the floor below rclpy) from the venv's rcl
# headers and libraries: sh bench/build_c_relay.sh VENV_PYTHON OUTPUT.
# The ROS wheels' libraries need their vendored ones (each wheel's *.libs folder, on the
# LD_LIBRARY_PATH the wheels' Python sets, which the linker searches too), and some of them
# (rmw_dds_common's Python typesupport) libpython, linked in although the relay never calls it.
set -eu
py=$1
out=$2
venv=$(cd "$(dirname "$py")/.." && pwd)
includes=$(for d in "$venv"/include/*/; do printf -- '-I%s ' "$d"; done)
libdir=$("$py" -c "import sysconfig; print(sysconfig.get_config_var('LIBDIR'))")
pylib=$("$py" -c "import sysconfig; print('python' + sysconfig.get_config_var('LDVERSION'))")
LD_LIBRARY_PATH=$("$py" -c "import os, rclpy; print(os.environ['LD_LIBRARY_PATH'])")
export LD_LIBRARY_PATH
# shellcheck disable=SC2086
${CC:-cc} -O2 -Wall -Wextra -o "$out" "$(dirname "$0")/c_relay.c" $includes -L"$venv/lib" \
  -Wl,--allow-shlib-undefined -lrcl -lrmw -lrcutils -lrosidl_runtime_c \
  -lnav_msgs__rosidl_typesupport_c -lsensor_msgs__rosidl_typesupport_c \
  -L"$libdir" -Wl,--no-as-needed -l"$pylib" -Wl,-rpath,"$libdir"
