# The granudrum command-line program.
add_executable(granudrum granudrum/main.cpp)
target_link_libraries(granudrum PRIVATE granudrum_lib CLI11::CLI11)
target_compile_definitions(granudrum PRIVATE GRANUDRUM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
granudrum_set_warnings(granudrum)
