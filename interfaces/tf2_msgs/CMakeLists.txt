# ROS 2 Jazzy's tf2_msgs (ros2/geometry2, branch jazzy, 0.36.4), its message TFMessage only:
# msg/TFMessage.msg and package.xml are that package's files unchanged, so the generated type
# hash (RIHS01) is the real one and tf2 on a full ROS install matches our /tf_static.
# Built by scripts/build-tf2-msgs into the venv: no registry here has a tf2_msgs wheel.
cmake_minimum_required(VERSION 3.21)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

# The PyPI wheels' exported <pkg>__rosidl_generator_py targets name the Python and numpy headers
# of the machine that built them (/opt/python/cp3XX-cp3XX/...), which CMake refuses as missing:
# keep only the include directories that exist here (rosidl_generator_py adds this venv's own).
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs)
    set(_kept "")
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_package()
