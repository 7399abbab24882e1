# Google Benchmark microbenchmarks (not run by the test suite). The harness of `granudrum bench`
# is harness/, built from the top-level CMakeLists.txt whatever GRANUDRUM_BUILD_BENCH says.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE granudrum_bench_harness benchmark::benchmark)
  granudrum_set_warnings(${name})
endforeach()
