#!/bin/sh
# Build the interface packages under interfaces/ and install them into a venv: tf2_msgs
# (TFMessage, for publish_tf), geographic_msgs (GeoPoint, GeoPose) and robot_localization
# (FromLL, FromLLArray, ToLL, SetDatum, for the node's geographic services), in that order.
#
# PyPI carries no wheel of them, but it carries ROS 2 Jazzy's ament_cmake, rosidl
# generators and typesupports (requirements.txt), so the venv builds the packages itself:
#   sh interfaces/install_interfaces.sh [PYTHON]
# PYTHON is the venv's interpreter (default: python3 on PATH, an activated venv's). The
# libraries go to the venv's lib/, which the ROS wheels put on LD_LIBRARY_PATH when they
# re-execute Python (ros_wheels_bootstrapper), the Python package to its site-packages.
# A ROS install has its own packages: this is for the pip route only (hence COLCON_IGNORE).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
python=$("${1:-python3}" -c 'import sys; print(sys.executable)')
prefix=$("$python" -c 'import sys; print(sys.prefix)')
if [ ! -x "$prefix/bin/cmake" ] || [ ! -d "$prefix/share/ament_cmake" ]; then
  echo "install_interfaces.sh: no cmake or ament_cmake in $prefix: give the venv's Python," \
    "after pip install -r requirements.txt" >&2
  exit 1
fi
build=$(mktemp -d)
trap 'rm -rf "$build"' EXIT
# The typesupports are found through the ament index: the venv's, and nothing else (a
# sourced ROS install would mix in its own packages).
export AMENT_PREFIX_PATH="$prefix"
unset CMAKE_PREFIX_PATH
for package in tf2_msgs geographic_msgs robot_localization; do
  "$prefix/bin/cmake" -S "$here/$package" -B "$build/$package" -Wno-dev \
    -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
    -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_INSTALL_PREFIX="$prefix" \
    -DPython3_EXECUTABLE="$python" >"$build/$package.configure.log" 2>&1 \
    || { cat "$build/$package.configure.log"; exit 1; }
  "$prefix/bin/cmake" --build "$build/$package" --parallel "$(getconf _NPROCESSORS_ONLN)" \
    >"$build/$package.build.log" 2>&1 || { cat "$build/$package.build.log"; exit 1; }
  "$prefix/bin/cmake" --install "$build/$package" >"$build/$package.install.log" 2>&1 \
    || { cat "$build/$package.install.log"; exit 1; }
done
"$python" -c 'from tf2_msgs.msg import TFMessage; TFMessage()
from geographic_msgs.msg import GeoPoint, GeoPose; GeoPose(position=GeoPoint())
from robot_localization.srv import FromLL, FromLLArray, SetDatum, ToLL; FromLL.Request()'
echo "tf2_msgs, geographic_msgs and robot_localization built and installed into $prefix"
