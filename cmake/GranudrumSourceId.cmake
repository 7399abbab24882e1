# Run at build time (cmake -P): writes OUT, a C++ source defining granudrum::source_id(), the
# commit the program is built from (git describe --always --dirty with every tag excluded, so
# always the commit's hash, which the tests check), or "unknown" outside a git work tree. The
# file is replaced only when the text changes, so that an unchanged commit rebuilds nothing.
execute_process(
  COMMAND git -C "${SRC}" describe --always --dirty --abbrev=12 --exclude=*
  OUTPUT_VARIABLE id
  RESULT_VARIABLE rc
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT rc EQUAL 0 OR id STREQUAL "")
  set(id "unknown")
endif()
set(text "// Generated at build time by cmake/GranudrumSourceId.cmake: the commit of this build.\n#include \"granudrum/core/source_id.hpp\"\n\nnamespace granudrum {\nconst char* source_id() { return \"${id}\"; }\n} // namespace granudrum\n")
if(EXISTS "${OUT}")
  file(READ "${OUT}" old)
else()
  set(old "")
endif()
if(NOT old STREQUAL text)
  file(WRITE "${OUT}" "${text}")
endif()
