#!/bin/sh
# Does a custom interface package (bridge_monitor_msgs/Assessment.msg) build with the rosidl wheels from
# PyPI, without a ROS install? Fresh venv in DIR (default /tmp/rosidl_probe), then cmake configure, build,
# install, and a pub/sub of the generated type through rclpy. Prints the time of each step and what failed.
# Usage: sh bench/rosidl_probe.sh [DIR]     (needs python3, cmake, gcc/g++, a package index)
set -u
DIR=${1:-/tmp/rosidl_probe}
PY=${PYTHON:-python3}
rm -rf "$DIR" && mkdir -p "$DIR/src/bridge_monitor_msgs/msg" && cd "$DIR" || exit 1
J=ros-jazzy
cat > src/bridge_monitor_msgs/package.xml <<'XML'
<?xml version="1.0"?>
<package format="3">
  <name>bridge_monitor_msgs</name>
  <version>0.1.0</version>
  <description>probe</description>
  <maintainer email="dev@example.com">dev</maintainer>
  <license>MIT</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
XML
# WORKAROUND=1 overrides the include path the std_msgs wheel exports (its build machine's Python)
cat > src/bridge_monitor_msgs/CMakeLists.txt <<'CMAKE'
cmake_minimum_required(VERSION 3.8)
project(bridge_monitor_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
if(WORKAROUND)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
  foreach(t IN ITEMS std_msgs::std_msgs__rosidl_generator_py builtin_interfaces::builtin_interfaces__rosidl_generator_py)
    if(TARGET ${t})
      set_target_properties(${t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS}")
    endif()
  endforeach()
endif()
rosidl_generate_interfaces(${PROJECT_NAME} "msg/Assessment.msg" DEPENDENCIES std_msgs)
ament_package()
CMAKE
printf 'std_msgs/Header header\nstring bridge_id\nuint32 sequence\nfloat64 mac_mean\nfloat64[] mac\n' \
  > src/bridge_monitor_msgs/msg/Assessment.msg
step() { t0=$(date +%s); "$@" > "$DIR/step.log" 2>&1; rc=$?; echo "$(( $(date +%s) - t0 )) s, exit $rc: $*" | cut -c1-150; \
  [ $rc -eq 0 ] || grep -m3 -A3 "Error\|error:" "$DIR/step.log" | cut -c1-150; return $rc; }
step $PY -m venv venv
step venv/bin/pip install -q "$J-rclpy[fastrtps]==7.1.6" "$J-common-interfaces==5.3.6" "$J-rosidl-default-generators==1.6.0" "$J-ament-cmake==2.5.4"
configure() { rm -rf build; AMENT_PREFIX_PATH="$DIR/venv" PATH="$DIR/venv/bin:$PATH" cmake -S src/bridge_monitor_msgs -B build \
  -DCMAKE_INSTALL_PREFIX="$DIR/install" -DPython3_EXECUTABLE="$DIR/venv/bin/python" "$@"; }
echo "== with only the meta-package wheels:"; step configure
# the wheels the meta-packages should have pulled in (found one configure error at a time)
EXTRA=""
for p in ament-package==0.16.4 ament-cmake-include-directories==2.5.4 ament-cmake-libraries==2.5.4 \
  ament-cmake-export-definitions==2.5.4 ament-cmake-export-dependencies==2.5.4 ament-cmake-export-include-directories==2.5.4 \
  ament-cmake-export-interfaces==2.5.4 ament-cmake-export-libraries==2.5.4 ament-cmake-export-link-flags==2.5.4 \
  ament-cmake-export-targets==2.5.4 ament-cmake-gen-version-h==2.5.4 ament-cmake-target-dependencies==2.5.4 \
  ament-cmake-test==2.5.4 ament-cmake-version==2.5.4 ament-cmake-python==2.5.4 ament-cmake-ros==0.12.0 \
  ament-cmake-gmock==2.5.4 ament-cmake-gtest==2.5.4 ament-cmake-pytest==2.5.4 python-cmake-module==0.11.1 \
  rosidl-core-generators==0.2.0 rosidl-generator-c==4.6.6 rosidl-generator-cpp==4.6.6 rosidl-generator-py==0.22.2 \
  rosidl-generator-type-description==4.6.6 rosidl-typesupport-c==3.2.2 rosidl-typesupport-cpp==3.2.2 \
  rosidl-typesupport-fastrtps-c==3.6.2 rosidl-typesupport-fastrtps-cpp==3.6.2 rosidl-typesupport-introspection-c==4.6.6 \
  rosidl-typesupport-introspection-cpp==4.6.6 rosidl-cmake==4.6.6 rosidl-adapter==4.6.6 rosidl-cli==4.6.6 \
  rosidl-parser==4.6.6 rosidl-pycommon==4.6.6; do EXTRA="$EXTRA $J-$p"; done
EXTRA="$EXTRA catkin-pkg==1.1.1"  # ament_cmake_core runs it on package.xml
echo "== with the $(echo $EXTRA | wc -w) wheels they lack:"; step venv/bin/pip install -q $EXTRA
step configure
echo "== with the include-path workaround:"; step configure -DWORKAROUND=ON && step cmake --build build -j2 \
  && step cmake --install build
cat > pubsub.py <<'PY'
import time
import rclpy
from bridge_monitor_msgs.msg import Assessment
rclpy.init()
a, b = rclpy.create_node("a"), rclpy.create_node("b")
got = []
b.create_subscription(Assessment, "t", got.append, 10)
pub = a.create_publisher(Assessment, "t", 10)
ex = rclpy.executors.SingleThreadedExecutor()
ex.add_node(a)
ex.add_node(b)
end = time.time() + 10
while not got and time.time() < end:
    pub.publish(Assessment(bridge_id="b1", sequence=3, mac_mean=0.99, mac=[0.9, 0.8]))
    ex.spin_once(timeout_sec=0.1)
print("received:", got[:1])
PY
echo "== pub/sub of the generated type (PYTHONPATH and LD_LIBRARY_PATH set by hand):"
SP=$(ls -d "$DIR"/install/lib/python3*/site-packages 2>/dev/null)
step env PYTHONPATH="$SP" LD_LIBRARY_PATH="$DIR/install/lib" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST venv/bin/python pubsub.py \
  && grep received "$DIR/step.log"
echo "== the same without LD_LIBRARY_PATH:"
step env PYTHONPATH="$SP" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST venv/bin/python pubsub.py && grep received "$DIR/step.log"
