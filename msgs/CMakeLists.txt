cmake_minimum_required(VERSION 3.8)
project(lifelong_msgs)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(rosidl_default_generators REQUIRED)

# Keep this list in step with msg/: the Rust crate's test `msg_files` fails if a file is missing here.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ShiftSpec.msg"
  "msg/ScheduledShift.msg"
  "msg/ShiftSchedule.msg"
  "msg/ShiftCommand.msg"
  "msg/ShiftEvent.msg"
  "msg/CommandResult.msg"
  "msg/Changepoint.msg"
  "msg/Metric.msg"
  "msg/Progress.msg"
  "msg/LinkFrame.msg"
  DEPENDENCIES builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
