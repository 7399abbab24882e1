# libFuzzer targets of the hostile-input readers: fuzz_config, fuzz_bed, fuzz_stl, fuzz_state,
# fuzz_sweep (the sweep file) and fuzz_cli (the program's command line) (docs/testing.md). Only with -DGRANUDRUM_BUILD_FUZZERS=ON and clang, in a build folder of its
# own; scripts/fuzz.sh configures it as
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DGRANUDRUM_BUILD_FUZZERS=ON \
#     -DGRANUDRUM_BUILD_TESTS=OFF -DGRANUDRUM_BUILD_BENCH=OFF -DGRANUDRUM_OPENMP=OFF
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GRANUDRUM_BUILD_FUZZERS needs clang and libFuzzer (Debian: clang libclang-rt-14-dev); "
                      "configure a fresh build folder with CC=clang CXX=clang++")
endif()

# The library is built with coverage instrumentation (fuzzer-no-link) and the sanitizers, so
# that coverage guides the fuzzer through the readers and ASan/UBSan see inside them. UBSan
# does not recover: every report stops the run as a crash the fuzzer keeps.
# GRANUDRUM_FUZZ_EXTRA_FLAGS (e.g. -fno-sanitize=nonnull-attribute) lets one look past a known,
# not yet fixed report while triaging; CI leaves it empty.
set(GRANUDRUM_FUZZ_EXTRA_FLAGS "" CACHE STRING "Extra compile flags of the fuzz build (triage only)")
separate_arguments(fuzz_extra UNIX_COMMAND "${GRANUDRUM_FUZZ_EXTRA_FLAGS}")
set(GRANUDRUM_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
                              ${fuzz_extra})
target_compile_options(granudrum_lib PRIVATE -fsanitize=fuzzer-no-link ${GRANUDRUM_FUZZ_SANITIZERS})
# Whatever else links the library in this folder (apps, tests if enabled) gets the runtimes.
target_link_options(granudrum_lib INTERFACE -fsanitize=address,undefined)

# toml++ is compiled into the library header-only here instead of linked from Debian's
# libtomlplusplus.so (built by gcc, uninstrumented): the TOML parser itself is then fuzzed with
# coverage feedback and under the sanitizers.
set_target_properties(PkgConfig::TOMLPP PROPERTIES INTERFACE_COMPILE_OPTIONS "" INTERFACE_LINK_LIBRARIES ""
                                                   INTERFACE_LINK_OPTIONS "" INTERFACE_LINK_DIRECTORIES "")
target_compile_definitions(granudrum_lib PRIVATE TOML_HEADER_ONLY=1)

# The command line's library is instrumented too (fuzz_cli's code under test).
target_compile_options(granudrum_cli PRIVATE -fsanitize=fuzzer-no-link ${GRANUDRUM_FUZZ_SANITIZERS})
foreach(target config bed stl state sweep cli)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE granudrum_cli)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer ${GRANUDRUM_FUZZ_SANITIZERS})
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer ${GRANUDRUM_FUZZ_SANITIZERS})
  granudrum_set_warnings(fuzz_${target})
endforeach()

# Writes the generated seeds (fuzz/corpus/*) and fuzz/config.dict: fuzz_make_seeds fuzz
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE granudrum_cli)
granudrum_set_warnings(fuzz_make_seeds)
