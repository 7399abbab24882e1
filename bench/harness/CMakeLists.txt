# The harness of `granudrum bench` (docs/benchmarks.md): the fixed drum cases, their beds (the
# peers' LAMMPS data file included), the timed loop and the result formats. It sits beside the
# library, not in it (granudrum_lib keeps to simulation and its analysis), and is built whatever
# GRANUDRUM_BUILD_BENCH says: the program's `bench` command needs it. With GRANUDRUM_MPI the same
# cases over MPI ranks are the library granudrum_bench_harness_mpi.
add_library(granudrum_bench_harness STATIC bench.cpp bench_report.cpp lammps_data_bed.cpp)
target_include_directories(granudrum_bench_harness PUBLIC ${PROJECT_SOURCE_DIR}/bench)
target_link_libraries(granudrum_bench_harness PUBLIC granudrum_lib)
granudrum_set_warnings(granudrum_bench_harness)

if(GRANUDRUM_MPI)
  add_library(granudrum_bench_harness_mpi STATIC distributed_bench.cpp)
  target_link_libraries(granudrum_bench_harness_mpi PUBLIC granudrum_bench_harness granudrum_mpi)
  granudrum_set_warnings(granudrum_bench_harness_mpi)
endif()
