# Included by myoe_msgs' CMakeLists.txt, so a plain `colcon build --base-paths src` works against
# the ros-jazzy-* PyPI wheels as well as a stock Jazzy install. The wheels' exported
# *__rosidl_generator_py targets name the Python and NumPy include directories of the machine
# that built them, so CMake stops with "Imported target ... includes non-existent path". At the
# end of the project's configure step this rewrites those paths to the include directories of
# the interpreter doing this build. A stock Jazzy install has correct paths and is left
# untouched (only non-existent directories are replaced).

find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

function(myoe_fix_wheel_include_dirs)
  get_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_fixed "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(NOT _dir MATCHES "^\\$<" AND NOT EXISTS "${_dir}")
        set(_changed TRUE)
        if(_dir MATCHES "numpy")
          list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
        elseif(_dir MATCHES "python3")
          list(APPEND _fixed ${Python3_INCLUDE_DIRS})
        endif()
      else()
        list(APPEND _fixed "${_dir}")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
      message(STATUS "myoe: rewrote wheel include paths of ${_target}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL myoe_fix_wheel_include_dirs)
