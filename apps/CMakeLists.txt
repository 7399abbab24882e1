# The granudrum command-line program. With GRANUDRUM_MPI it runs on MPI ranks when an MPI
# launcher starts it (parallel_launch_mpi.cpp); without, parallel_launch_serial.cpp.
if(GRANUDRUM_MPI)
  add_executable(granudrum granudrum/main.cpp granudrum/parallel_launch_mpi.cpp)
  target_link_libraries(granudrum PRIVATE granudrum_mpi granudrum_lib CLI11::CLI11)
else()
  add_executable(granudrum granudrum/main.cpp granudrum/parallel_launch_serial.cpp)
  target_link_libraries(granudrum PRIVATE granudrum_lib CLI11::CLI11)
endif()
target_compile_definitions(granudrum PRIVATE GRANUDRUM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
granudrum_set_warnings(granudrum)
