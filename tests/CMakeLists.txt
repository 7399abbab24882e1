# Six CTest labels: unit (hand-worked values), regression (recorded references), hostile (the
# hostile user's probes), validation (closed-form physics, the study's step included), mpi (below)
# and style (the format check at the end); docs/testing.md. Each tests/<tier>/test_*.cpp is one executable.
find_package(GTest REQUIRED)
include(GoogleTest)
foreach(tier unit regression validation hostile)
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

# The fuzz regressions replay the command-line target too, which needs the program's command
# line (apps/granudrum/command_line.cpp).
target_link_libraries(unit_test_fuzz_regressions PRIVATE granudrum_cli)
# The command line's own checks (the resume's among them).
target_link_libraries(unit_test_command_line PRIVATE granudrum_cli)
# The bench harness (bench/harness/) is not in the library.
target_link_libraries(unit_test_bench_results PRIVATE granudrum_bench_harness)
# The binary .vtu test decompresses the binary_zlib blocks itself.
target_link_libraries(unit_test_vtk_binary PRIVATE ZLIB::ZLIB)

# The fuzz seeds' generator (fuzz/make_seeds.cpp) in the normal build too, so that the seeds
# need no clang build to be rewritten, and a test that the committed ones are what it writes
# (and are accepted): `build/tests/make_fuzz_seeds fuzz` from the source tree rewrites them.
add_executable(make_fuzz_seeds ${PROJECT_SOURCE_DIR}/fuzz/make_seeds.cpp)
target_link_libraries(make_fuzz_seeds PRIVATE granudrum_cli)
granudrum_set_warnings(make_fuzz_seeds)
add_test(NAME FuzzSeeds.CommittedSeedsAreCurrent
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/check_fuzz_seeds.sh
                 $<TARGET_FILE:make_fuzz_seeds> ${PROJECT_SOURCE_DIR}/fuzz
                 ${CMAKE_CURRENT_BINARY_DIR}/fuzz-seeds-check)
set_tests_properties(FuzzSeeds.CommittedSeedsAreCurrent PROPERTIES LABELS regression)

# VTK's own reader (Debian's python3-vtk9, from scripts/install-deps.sh) opens the particles,
# drum and .pvd series of a short run in each output.vtk_format and checks them against the
# run's CSV snapshots (tests/io/check_vtu_with_vtk.py). Exit status 77, a skip, only when VTK for
# Python is missing. python3-vtk9 is a module of Debian's own python3, /usr/bin/python3, which a
# python3 found first on the PATH (pyenv, a virtual environment) does not see: that one is used.
find_program(GRANUDRUM_VTK_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(GRANUDRUM_VTK_PYTHON NAMES python3)
if(GRANUDRUM_VTK_PYTHON)
  add_test(NAME VtkReader.OpensEverySnapshotFormatOfARun
           COMMAND ${GRANUDRUM_VTK_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/io/check_vtu_with_vtk.py
                   $<TARGET_FILE:granudrum> ${PROJECT_SOURCE_DIR}/examples/quick-wet.toml)
  set_tests_properties(VtkReader.OpensEverySnapshotFormatOfARun
                       PROPERTIES LABELS regression SKIP_RETURN_CODE 77 TIMEOUT 300
                                  ENVIRONMENT "OMP_NUM_THREADS=1")
else()
  message(WARNING "python3 not found: no VtkReader test (run scripts/install-deps.sh)")
endif()

# The python tier (GRANUDRUM_BUILD_PYTHON=ON only; docs/testing.md, docs/python.md): pytest
# (Debian's python3-pytest) under Debian's python3 on the package of build/python, one CTest test
# per tests/python/test_*.py. The tests run the program too (GRANUDRUM_EXECUTABLE) to compare.
if(GRANUDRUM_BUILD_PYTHON)
  file(GLOB python_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(src ${python_tests})
    get_filename_component(name ${src} NAME_WE)
    add_test(NAME Python.${name}
             COMMAND ${GRANUDRUM_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
                     --basetemp=${CMAKE_CURRENT_BINARY_DIR}/python-tmp-${name} ${src})
    set_tests_properties(
      Python.${name}
      PROPERTIES LABELS python TIMEOUT 600
                 ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;\
OMP_NUM_THREADS=1;GRANUDRUM_EXECUTABLE=$<TARGET_FILE:granudrum>;\
GRANUDRUM_SOURCE_DIR=${PROJECT_SOURCE_DIR};GRANUDRUM_BINARY_DIR=${PROJECT_BINARY_DIR};\
GRANUDRUM_CMAKE=${CMAKE_COMMAND}")
  endforeach()
endif()

# The mpi tier (GRANUDRUM_MPI=ON only): each tests/mpi/test_*.cpp is one executable with the
# MPI GoogleTest main (tests/mpi/mpi_test_main.cpp), one CTest test run on 2 ranks by mpiexec
# (docs/mpi.md). The environment lets Open MPI run as root and on a machine with no network:
# shared memory between the ranks (TCP on loopback as the fallback), local launch without ssh,
# no core binding (ctest runs two tests side by side), no single-copy mechanism (it needs
# ptrace, which containers often forbid).
if(GRANUDRUM_MPI)
  set(mpi_ranks 2)
  set(mpi_flags ${MPIEXEC_PREFLAGS})
  execute_process(COMMAND ${MPIEXEC_EXECUTABLE} --version OUTPUT_VARIABLE mpiexec_version
                  ERROR_QUIET RESULT_VARIABLE mpiexec_status)
  if(mpiexec_version MATCHES "Open MPI|OpenRTE")
    list(APPEND mpi_flags --oversubscribe) # two ranks even where fewer cores are free
  endif()
  set(mpi_environment
      OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
      OMPI_MCA_plm=isolated OMPI_MCA_btl=self,vader,tcp OMPI_MCA_btl_tcp_if_include=lo
      OMPI_MCA_oob_tcp_if_include=lo OMPI_MCA_btl_vader_single_copy_mechanism=none
      OMPI_MCA_hwloc_base_binding_policy=none OMPI_MCA_rmaps_base_oversubscribe=1
      OMPI_MCA_mpi_yield_when_idle=1 PMIX_MCA_gds=hash OMP_NUM_THREADS=1)
  if(GRANUDRUM_SANITIZE)
    # Open MPI's own allocations at MPI_Init are never freed; the slow unwinder lets the
    # suppressions see through the components it has unloaded by then.
    list(APPEND mpi_environment
         LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/mpi/lsan.supp:fast_unwind_on_malloc=0)
  endif()
  file(GLOB mpi_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mpi/test_*.cpp)
  foreach(src ${mpi_sources})
    get_filename_component(name ${src} NAME_WE)
    add_executable(mpi_${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_test_main.cpp)
    target_link_libraries(mpi_${name} PRIVATE granudrum_mpi GTest::gtest)
    if(name STREQUAL "test_distributed_bench")
      target_link_libraries(mpi_${name} PRIVATE granudrum_bench_harness_mpi)
    endif()
    target_include_directories(mpi_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(mpi_${name} PRIVATE GRANUDRUM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   GRANUDRUM_BINARY_DIR="${PROJECT_BINARY_DIR}")
    granudrum_set_warnings(mpi_${name})
    add_test(NAME mpi_${name}
             COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${mpi_ranks} ${mpi_flags}
                     $<TARGET_FILE:mpi_${name}> ${MPIEXEC_POSTFLAGS})
    # 600 s: the longest (distributed_run) takes 100 s alone and several times that beside a
    # loaded -j2 suite.
    set_tests_properties(mpi_${name} PROPERTIES LABELS mpi PROCESSORS ${mpi_ranks} TIMEOUT 600
                                                ENVIRONMENT "${mpi_environment}")
  endforeach()
endif()

# The physics references of the regression tier (docs/testing.md, "References"): the quick dry
# and wet drums on a bed that is not among the references, checked against the window means and
# bed-to-bed spread recorded from three other beds (tests/data/reference/, made by
# tools/reference_series.py). A change of the physics moves them; a test that compares a run
# with itself would not see it.
foreach(example quick-drum quick-wet)
  add_test(NAME References.${example}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/check_reference.sh
                   $<TARGET_FILE:granudrum> ${PROJECT_SOURCE_DIR}/examples/${example}.toml
                   ${CMAKE_CURRENT_SOURCE_DIR}/data/reference/${example}.csv
                   ${CMAKE_CURRENT_BINARY_DIR}/reference-${example})
  set_tests_properties(References.${example} PROPERTIES LABELS regression TIMEOUT 900)
endforeach()

# Every C++ source follows .clang-format (scripts/check-format.sh). clang-format comes with
# scripts/install-deps.sh; a build without it says so and has no style test.
find_program(CLANG_FORMAT_EXECUTABLE clang-format)
if(CLANG_FORMAT_EXECUTABLE)
  add_test(NAME Style.SourcesFollowClangFormat
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-format.sh)
  set_tests_properties(Style.SourcesFollowClangFormat PROPERTIES LABELS style)
else()
  message(WARNING "clang-format not found: no Style.SourcesFollowClangFormat test "
                  "(run scripts/install-deps.sh)")
endif()

# The library's folders include each other only downwards (scripts/check-layering.sh,
# docs/ARCHITECTURE.md "Which folder may include which").
add_test(NAME Style.FoldersIncludeDownwards COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-layering.sh)
set_tests_properties(Style.FoldersIncludeDownwards PROPERTIES LABELS style)

# No function of src/ or apps/ above 80 lines (scripts/check-function-size.sh: clang-tidy's
# readability-function-size over this build's compile_commands.json, which CMakeLists.txt always
# exports). About 3 min of one core: it runs beside the other tests.
find_program(CLANG_TIDY_EXECUTABLE clang-tidy)
if(CLANG_TIDY_EXECUTABLE)
  add_test(NAME Style.NoFunctionAbove80Lines
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-function-size.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(Style.NoFunctionAbove80Lines PROPERTIES LABELS style TIMEOUT 1800)
else()
  message(WARNING "clang-tidy not found: no Style.NoFunctionAbove80Lines test "
                  "(run scripts/install-deps.sh)")
endif()
