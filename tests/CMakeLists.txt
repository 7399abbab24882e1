# Three CTest labels: unit (hand-worked values), regression (recorded references),
# validation (closed-form physics). Each tests/<tier>/test_*.cpp is one executable.
find_package(GTest REQUIRED)
include(GoogleTest)
foreach(tier unit regression validation)
  file(GLOB tier_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${tier}/test_*.cpp)
  foreach(src ${tier_sources})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${tier}_${name} ${src})
    target_link_libraries(${tier}_${name} PRIVATE granudrum_lib GTest::gtest GTest::gtest_main)
    target_include_directories(${tier}_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(${tier}_${name} PRIVATE GRANUDRUM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                      GRANUDRUM_BINARY_DIR="${PROJECT_BINARY_DIR}")
    granudrum_set_warnings(${tier}_${name})
    # One OpenMP thread per test: ctest runs tests side by side on the two cores; tests that
    # check threading ask for their thread count explicitly.
    gtest_discover_tests(${tier}_${name} PROPERTIES LABELS ${tier} ENVIRONMENT "OMP_NUM_THREADS=1"
                         DISCOVERY_TIMEOUT 60)
  endforeach()
endforeach()
