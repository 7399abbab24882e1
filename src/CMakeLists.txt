# The granudrum library: every source under src/granudrum but the code that calls MPI
# (granudrum/parallel/mpi/), which is the library granudrum_mpi, built when GRANUDRUM_MPI is ON.
file(GLOB_RECURSE GRANUDRUM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/granudrum/*.cpp)
list(FILTER GRANUDRUM_SOURCES EXCLUDE REGEX "/granudrum/parallel/mpi/")
# The commit of the build (core/source_id.hpp), regenerated at every build, rewritten only when
# it changes.
set(GRANUDRUM_SOURCE_ID_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/source_id.cpp)
add_custom_target(granudrum_source_id
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${GRANUDRUM_SOURCE_ID_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/GranudrumSourceId.cmake
  BYPRODUCTS ${GRANUDRUM_SOURCE_ID_CPP}
  COMMENT "granudrum: the commit of this build"
  VERBATIM)
add_library(granudrum_lib STATIC ${GRANUDRUM_SOURCES} ${GRANUDRUM_SOURCE_ID_CPP})
add_dependencies(granudrum_lib granudrum_source_id)
target_include_directories(granudrum_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(granudrum_lib PUBLIC GRANUDRUM_VERSION="${PROJECT_VERSION}")
target_link_libraries(granudrum_lib PUBLIC fmt::fmt nlohmann_json::nlohmann_json PkgConfig::TOMLPP)
target_link_libraries(granudrum_lib PRIVATE ZLIB::ZLIB) # io/vtk_writer.cpp only
target_link_libraries(granudrum_lib PRIVATE Eigen3::Eigen) # analysis/kinetic_fit.cpp only
if(GRANUDRUM_OPENMP)
  target_link_libraries(granudrum_lib PUBLIC OpenMP::OpenMP_CXX)
endif()
granudrum_set_warnings(granudrum_lib)

if(GRANUDRUM_MPI)
  file(GLOB_RECURSE GRANUDRUM_MPI_SOURCES CONFIGURE_DEPENDS
       ${CMAKE_CURRENT_SOURCE_DIR}/granudrum/parallel/mpi/*.cpp)
  add_library(granudrum_mpi STATIC ${GRANUDRUM_MPI_SOURCES})
  target_link_libraries(granudrum_mpi PUBLIC granudrum_lib MPI::MPI_CXX)
  granudrum_set_warnings(granudrum_mpi)
endif()
