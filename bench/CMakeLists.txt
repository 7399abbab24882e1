# Google Benchmark microbenchmarks (not run by the test suite).
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE granudrum_lib benchmark::benchmark)
  granudrum_set_warnings(${name})
endforeach()

# The development driver of the distributed bench (docs/benchmarks.md): `granudrum bench`'s
# options over MPI ranks, until the program's own bench command runs on MPI.
if(GRANUDRUM_MPI)
  add_executable(granudrum_mpi_bench mpi_bench_main.cpp)
  target_link_libraries(granudrum_mpi_bench PRIVATE granudrum_mpi CLI11::CLI11)
  granudrum_set_warnings(granudrum_mpi_bench)
endif()
