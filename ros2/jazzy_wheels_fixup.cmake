# For building ros2/beaksense_msgs against the ROS 2 Jazzy wheels of the Python package
# index (make test-ros2), given as -DCMAKE_PROJECT_INCLUDE=<this file>; a colcon build on a
# ROS 2 installation does not need it. The wheels' exported CMake targets name the Python
# and NumPy include directories of the machine that built them (/opt/python/cp312-cp312/...);
# at the end of the configure step this rewrites them to those of Python3_EXECUTABLE.
cmake_language(DEFER CALL _beaksense_fix_wheel_includes)

function(_beaksense_fix_wheel_includes)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c "import sysconfig; print(sysconfig.get_paths()['include'])"
    OUTPUT_VARIABLE py_include OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
    OUTPUT_VARIABLE np_include OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
  get_property(targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(dirs)
      list(TRANSFORM dirs REPLACE "^/opt/python/[^/]+/include/python3[.0-9]*$" "${py_include}")
      list(TRANSFORM dirs REPLACE
        "^/opt/python/[^/]+/lib/python3[.0-9]*/site-packages/numpy/_core/include$" "${np_include}")
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${dirs}")
    endif()
  endforeach()
endfunction()
