# Included at project() (CMAKE_PROJECT_INCLUDE) by tools/build_interfaces.sh.
#
# The ROS 2 wheels on PyPI were built in a manylinux container: the CMake exports of their
# generated Python targets (<pkg>::<pkg>__rosidl_generator_py, share/<pkg>/cmake/
# export_<pkg>__rosidl_generator_pyExport.cmake) name that machine's Python and NumPy headers,
# /opt/python/cp311-cp311/include/python3.11 and .../site-packages/numpy/_core/include, in
# INTERFACE_INCLUDE_DIRECTORIES. CMake refuses to generate a build that links an imported target
# with a missing include directory. At the end of the configure step (cmake_language(DEFER)), every
# imported target's missing Python / NumPy include directory is replaced by the headers of the
# Python this build uses (FindPython3); the installed wheels are left as they are.
cmake_minimum_required(VERSION 3.21)

function(_snake_head_fix_wheel_include_dirs)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  get_directory_property(_targets IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_fixed "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(EXISTS "${_dir}" OR _dir MATCHES "^\\$<")
        list(APPEND _fixed "${_dir}")
      elseif(_dir MATCHES "/numpy/(_core|core)/include$")
        list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
        set(_changed TRUE)
      elseif(_dir MATCHES "/include/python3\\.[0-9]+$")
        list(APPEND _fixed ${Python3_INCLUDE_DIRS})
        set(_changed TRUE)
      else()
        list(APPEND _fixed "${_dir}")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
      message(STATUS "wheel include directories of ${_target} -> ${_fixed}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER CALL _snake_head_fix_wheel_include_dirs)
