# The granudrum command-line program. With GRANUDRUM_MPI it runs on MPI ranks when an MPI
# launcher starts it (parallel_launch_mpi.cpp); without, parallel_launch_serial.cpp. Its command
# line (command_line.cpp) is a library of its own, granudrum_cli, which the command-line fuzz
# target and its regression test share.
add_library(granudrum_cli STATIC granudrum/command_line.cpp)
target_include_directories(granudrum_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/granudrum)
target_link_libraries(granudrum_cli PUBLIC granudrum_lib granudrum_bench_harness CLI11::CLI11)
granudrum_set_warnings(granudrum_cli)
if(GRANUDRUM_MPI)
  add_executable(granudrum granudrum/main.cpp granudrum/parallel_launch_mpi.cpp)
  target_link_libraries(granudrum PRIVATE granudrum_bench_harness_mpi granudrum_cli)
else()
  add_executable(granudrum granudrum/main.cpp granudrum/parallel_launch_serial.cpp)
  target_link_libraries(granudrum PRIVATE granudrum_cli)
endif()
target_compile_definitions(granudrum PRIVATE GRANUDRUM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
granudrum_set_warnings(granudrum)
