# Warnings-as-errors and optional sanitizers, applied per target.
function(granudrum_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion -Werror)
  if(GRANUDRUM_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
    # GCC's flow analysis sees through the sanitizer instrumentation poorly: at -O1 (preset asan)
    # it reports maybe-uninitialized inside libstdc++ (std::regex, std::function) where nothing
    # is; ASan and UBSan themselves check the real thing at run time.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
    endif()
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()
