// libFuzzer target of load_simulation_state (a checkpoint payload).
// granudrum::Error is the expected refusal of malformed input; any other exception, a crash,
// a sanitizer report or a hang is a finding (scripts/fuzz.sh, docs/testing.md).
#include "fuzz_readers.hpp"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    granudrum::fuzzing::read_state(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const granudrum::Error&) {
    // refused with a message: the expected outcome for most inputs
  }
  return 0;
}
