cmake_minimum_required(VERSION 3.8)
project(myoe_msgs)

# the ros-jazzy-* wheels export include paths of the machine that built them; a no-op elsewhere
include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/fix_wheel_include_dirs.cmake")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Observation.msg"
  "msg/Action.msg"
  "msg/ObservationBatch.msg"
  "msg/ActionBatch.msg"
  "msg/NamedTensor.msg"
  "msg/TensorBatch.msg"
  "msg/EpisodeChunk.msg"
  "msg/PolicyWeights.msg"
  "msg/EpisodeResult.msg"
  "msg/RobotSpec.msg"
  "srv/Reset.srv"
  "srv/GetSpec.srv"
  "srv/InsertChunk.srv"
  "srv/MayInsert.srv"
  "srv/Sample.srv"
  "srv/Stats.srv"
  "srv/SetMode.srv"
  "srv/RebootServo.srv"
  DEPENDENCIES builtin_interfaces std_msgs sensor_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
