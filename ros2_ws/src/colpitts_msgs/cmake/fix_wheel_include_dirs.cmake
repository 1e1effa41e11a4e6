# The ros-jazzy-* wheels export CMake targets (for example
# std_msgs::std_msgs__rosidl_generator_py) whose INTERFACE_INCLUDE_DIRECTORIES
# name the Python of the host that built the wheels, such as
# /opt/python/cp311-cp311/include/python3.11 and its numpy include directory.
# CMake refuses to generate with non-existent include directories, so this
# replaces exactly those two kinds of path with this machine's Python and numpy
# include directories. Paths that exist (a system ROS 2 install) are untouched,
# so the function is a no-op there.
function(fix_wheel_include_dirs)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  get_property(imported_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS imported_targets)
    get_target_property(include_dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT include_dirs)
      continue()
    endif()
    set(fixed_dirs "")
    set(changed FALSE)
    foreach(dir IN LISTS include_dirs)
      if(EXISTS "${dir}")
        list(APPEND fixed_dirs "${dir}")
      elseif(dir MATCHES "/include/python3\\.[0-9]+$")
        list(APPEND fixed_dirs ${Python3_INCLUDE_DIRS})
        set(changed TRUE)
      elseif(dir MATCHES "/numpy/(_core|core)/include$")
        list(APPEND fixed_dirs ${Python3_NumPy_INCLUDE_DIRS})
        set(changed TRUE)
      else()
        list(APPEND fixed_dirs "${dir}")
      endif()
    endforeach()
    if(changed)
      message(STATUS "fix_wheel_include_dirs: ${target} now uses ${Python3_INCLUDE_DIRS}")
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed_dirs}")
    endif()
  endforeach()
endfunction()
