# The granudrum command-line program.
add_executable(granudrum granudrum/main.cpp)
target_link_libraries(granudrum PRIVATE granudrum_lib CLI11::CLI11)
granudrum_set_warnings(granudrum)
