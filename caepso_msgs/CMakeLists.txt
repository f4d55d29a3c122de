cmake_minimum_required(VERSION 3.8)
project(caepso_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AreaChoice.msg"
  "msg/AreaCredits.msg"
  "msg/Detection.msg"
  "msg/GroundTruth.msg"
  "msg/Help.msg"
  "msg/Join.msg"
  "msg/KnowledgeShare.msg"
  "msg/MaskCell.msg"
  "msg/Observation.msg"
  "msg/RadioStats.msg"
  "msg/RobotCommand.msg"
  "msg/RobotState.msg"
  "msg/SurvivorState.msg"
  "msg/WorldDescription.msg"
  "msg/WorldEvent.msg"
  "msg/WorldEvents.msg"
  "msg/WorldStatus.msg"
  "action/RunMission.action"
  DEPENDENCIES std_msgs geometry_msgs action_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
