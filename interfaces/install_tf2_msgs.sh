#!/bin/sh
# Build the tf2_msgs interface package (interfaces/tf2_msgs) and install it into a venv.
#
# PyPI carries no tf2_msgs wheel, but it carries ROS 2 Jazzy's ament_cmake, rosidl
# generators and typesupports (requirements.txt), so the venv builds the package itself:
#   sh interfaces/install_tf2_msgs.sh [PYTHON]
# PYTHON is the venv's interpreter (default: python3 on PATH, an activated venv's). The
# libraries go to the venv's lib/, which the ROS wheels put on LD_LIBRARY_PATH when they
# re-execute Python (ros_wheels_bootstrapper), the Python package to its site-packages.
# A ROS install has its own tf2_msgs: this is for the pip route only (hence COLCON_IGNORE).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
python=$("${1:-python3}" -c 'import sys; print(sys.executable)')
prefix=$("$python" -c 'import sys; print(sys.prefix)')
if [ ! -x "$prefix/bin/cmake" ] || [ ! -d "$prefix/share/ament_cmake" ]; then
  echo "install_tf2_msgs.sh: no cmake or ament_cmake in $prefix: give the venv's Python," \
    "after pip install -r requirements.txt" >&2
  exit 1
fi
build=$(mktemp -d)
trap 'rm -rf "$build"' EXIT
# The typesupports are found through the ament index: the venv's, and nothing else (a
# sourced ROS install would mix in its own packages).
export AMENT_PREFIX_PATH="$prefix"
unset CMAKE_PREFIX_PATH
"$prefix/bin/cmake" -S "$here/tf2_msgs" -B "$build" -Wno-dev \
  -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
  -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_INSTALL_PREFIX="$prefix" \
  -DPython3_EXECUTABLE="$python" >"$build/configure.log" 2>&1 \
  || { cat "$build/configure.log"; exit 1; }
"$prefix/bin/cmake" --build "$build" --parallel "$(getconf _NPROCESSORS_ONLN)" \
  >"$build/build.log" 2>&1 || { cat "$build/build.log"; exit 1; }
"$prefix/bin/cmake" --install "$build" >"$build/install.log" 2>&1 \
  || { cat "$build/install.log"; exit 1; }
"$python" -c 'from tf2_msgs.msg import TFMessage; TFMessage()'
echo "tf2_msgs built and installed into $prefix"
