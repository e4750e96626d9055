#pragma once
// The fuzz target's entry point, shared by the libFuzzer binary (fuzz/fuzz_scene.cpp, clang)
// and the replay tool that runs a corpus through it under any compiler (fuzz/replay_main.cpp).
//
// An input is a scene file's text, optionally followed by a line `#set` and one `--set`
// override per line. The scene is loaded, held to small size limits and, if it passes, built.
// Bad input must be a SceneError; anything else (another exception, a crash, a hang) is a bug.

#include <cstddef>
#include <cstdint>

namespace ipsph::fuzz {

/// Runs one input; aborts (with the exception's text on stderr) if bad input is not reported
/// as a SceneError.
void run_scene_input(const std::uint8_t* data, std::size_t size);

}  // namespace ipsph::fuzz
