# The Python package granudrum (docs/python.md): the pybind11 module granudrum._granudrum over
# granudrum_lib and the pure-Python modules of python/granudrum (readers, pictures). The build
# tree holds the importable package in build/python (PYTHONPATH=build/python);
#   cmake --install build --component python --prefix ~/.local
# installs it into the user's site-packages, with the program (bin/granudrum, which sweeps run)
# and the tools (share/granudrum/tools, which draw the pictures).

# The module is a shared object: the static library linked into it must be position independent.
set_target_properties(granudrum_lib PROPERTIES POSITION_INDEPENDENT_CODE ON)

# NO_EXTRAS: no link-time optimisation or stripping of the module; granudrum_lib is built as for
# the program, so that a run from Python is the program's run bit for bit.
pybind11_add_module(granudrum_python MODULE NO_EXTRAS src/module.cpp src/bind_config.cpp
                    src/bind_run.cpp src/bind_sweep.cpp)
set(package_dir ${PROJECT_BINARY_DIR}/python/granudrum)
set_target_properties(granudrum_python PROPERTIES OUTPUT_NAME _granudrum
                                                  LIBRARY_OUTPUT_DIRECTORY ${package_dir})
target_link_libraries(granudrum_python PRIVATE granudrum_lib)
granudrum_set_warnings(granudrum_python)

# The pure-Python modules, copied next to the module at every build.
file(GLOB package_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/granudrum/*.py)
set(package_copies)
foreach(source ${package_sources})
  get_filename_component(name ${source} NAME)
  add_custom_command(OUTPUT ${package_dir}/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy ${source} ${package_dir}/${name}
                     DEPENDS ${source})
  list(APPEND package_copies ${package_dir}/${name})
endforeach()
# Where the package finds the program and the tools: here the build tree's, once installed the
# installed ones (written by the install step below).
file(GENERATE OUTPUT ${package_dir}/_paths.py
     CONTENT "# Written by CMake: where the build tree's granudrum program and tools are.\n\
EXECUTABLE = \"$<TARGET_FILE:granudrum>\"\nTOOLS = \"${PROJECT_SOURCE_DIR}/tools\"\n")
add_custom_target(granudrum_python_files ALL DEPENDS ${package_copies})
add_dependencies(granudrum_python granudrum_python_files granudrum)

set(GRANUDRUM_PYTHON_INSTALL_DIR
    "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/site-packages"
    CACHE STRING "Where the python component installs the package, relative to the prefix (the \
user site of Debian's python3 for --prefix ~/.local)")
set(install_dir ${GRANUDRUM_PYTHON_INSTALL_DIR}/granudrum)
install(TARGETS granudrum_python LIBRARY DESTINATION ${install_dir} COMPONENT python)
install(FILES ${package_sources} DESTINATION ${install_dir} COMPONENT python)
install(TARGETS granudrum RUNTIME DESTINATION bin COMPONENT python)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/tools/ DESTINATION share/granudrum/tools COMPONENT python
        FILES_MATCHING PATTERN "*.py")
install(CODE "file(WRITE \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${install_dir}/_paths.py\"
  \"# Written by cmake --install: where the installed granudrum program and tools are.\\n\"
  \"EXECUTABLE = \\\"\${CMAKE_INSTALL_PREFIX}/bin/granudrum\\\"\\n\"
  \"TOOLS = \\\"\${CMAKE_INSTALL_PREFIX}/share/granudrum/tools\\\"\\n\")" COMPONENT python)
