cmake_minimum_required(VERSION 3.16)
project(robot_localization)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(geographic_msgs REQUIRED)
# Services: rosidl adds service_msgs, found here so that its targets are fixed up below.
find_package(service_msgs REQUIRED)

# The PyPI wheels export the include directories of the machine that built them
# (/opt/python/cp311-cp311/include/python3.11, among others); CMake refuses an imported
# target whose include directory does not exist, so keep only those that exist here.
function(drop_missing_include_directories)
  get_property(targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(dirs)
      set(kept)
      foreach(dir IN LISTS dirs)
        # Generator expressions are left for CMake to resolve.
        if(EXISTS "${dir}" OR dir MATCHES "^\\$<")
          list(APPEND kept "${dir}")
        endif()
      endforeach()
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${kept}")
    endif()
  endforeach()
endfunction()
drop_missing_include_directories()

rosidl_generate_interfaces(${PROJECT_NAME}
  srv/FromLL.srv
  srv/FromLLArray.srv
  srv/SetDatum.srv
  srv/ToLL.srv
  DEPENDENCIES geometry_msgs geographic_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
