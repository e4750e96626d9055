// libFuzzer target for the scene parser and the `--set` path (built with IPSPH_BUILD_FUZZ=ON
// under clang; docs/testing.md says how to run it).
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_scene_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ipsph::fuzz::run_scene_input(data, size);
  return 0;
}
