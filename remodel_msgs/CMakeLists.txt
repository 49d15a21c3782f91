cmake_minimum_required(VERSION 3.16)
project(remodel_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TactileSensorData.msg"
  "msg/FirstOrderParams.msg"
  "msg/SecondOrderParams.msg"
  "msg/Centroids.msg"
  "msg/WireEstimate.msg"
  "msg/WireContact.msg"
  "msg/GripperState.msg"
  "msg/CableDetection.msg"
  "srv/GripperMove.srv"
  "srv/GripperTrigger.srv"
  "srv/CollectMarkerView.srv"
  "action/GraspCable.action"
  "action/ExecuteTrajectory.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)

# On the pip route (ROS 2 from PyPI wheels) the exported
# <pkg>::<pkg>__rosidl_generator_py targets name the include directories of
# the machine that built the wheels. Re-point every such imported target at
# this machine's Python and numpy headers; done last, because
# rosidl_generate_interfaces finds further packages (service_msgs, ...).
# A full ROS install does not need this: pass -DREMODEL_FIX_WHEEL_INCLUDES=OFF.
option(REMODEL_FIX_WHEEL_INCLUDES "Re-point rosidl Python targets of pip wheels at local headers" ON)
if(REMODEL_FIX_WHEEL_INCLUDES)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _imported)
    if(_target MATCHES "__rosidl_generator_py$")
      set_target_properties(${_target} PROPERTIES
        INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
    endif()
  endforeach()
endif()

ament_package()
