// Tests of `ipsph render` (app/render.hpp): a tiny run drawn to PNGs (and an MP4 where ffmpeg
// is installed), and exit status 2 for a folder that is not a run with frames.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "test_support.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;
using testing_support::TempFolder;

/// Exit status of an ipsph command line (run from the source tree, as ctest does).
int ipsph(const std::string& arguments) {
  const std::string command = std::string(IPSPH_BINARY) + " " + arguments + " > /dev/null 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(Render, DrawsATinyRunToPngsAndAnMp4) {
  TempFolder out;
  const fs::path run = out.path() / "run";
  ASSERT_EQ(ipsph("run scenes/dam_break_2d.json --solver dfsph --end-time 0.03 --threads 1 --quiet "
                  "--set particle_spacing=0.005715 --out " +
                  run.string()),
            0);
  const bool has_ffmpeg = ::access("/usr/bin/ffmpeg", X_OK) == 0;
  const fs::path mp4 = out.path() / "run.mp4";
  ASSERT_EQ(ipsph("render " + run.string() + " --field compression" +
                  (has_ffmpeg ? " --mp4 " + mp4.string() : std::string())),
            0);
  for (int k = 0; k < 4; ++k) {  // t = 0, 0.01, 0.02, 0.03
    const fs::path png = run / "render" / ("frame_00000" + std::to_string(k) + ".png");
    ASSERT_TRUE(fs::is_regular_file(png)) << png;
    EXPECT_GT(fs::file_size(png), 5000u);
  }
  ASSERT_EQ(ipsph("render " + run.string() + " --png-every 2"), 0);
  EXPECT_TRUE(fs::is_regular_file(run / "render" / "frame_000001.png"));
  EXPECT_FALSE(fs::is_regular_file(run / "render" / "frame_000002.png"));
  if (has_ffmpeg) {
    EXPECT_TRUE(fs::is_regular_file(mp4));
    EXPECT_GT(fs::file_size(mp4), 1000u);
  } else {
    GTEST_SKIP() << "/usr/bin/ffmpeg is not installed: the MP4 part is not tested";
  }
}

TEST(Render, RefusesAFolderThatIsNotARunWithFrames) {
  TempFolder out;
  EXPECT_EQ(ipsph("render " + (out.path() / "missing").string()), 2);
  EXPECT_EQ(ipsph("render " + out.path().string()), 2);  // no summary.json
  const fs::path run = out.path() / "run";
  ASSERT_EQ(ipsph("run scenes/dam_break_2d.json --solver dfsph --end-time 0.01 --threads 1 --quiet "
                  "--no-frames --set particle_spacing=0.005715 --out " +
                  run.string()),
            0);
  EXPECT_EQ(ipsph("render " + run.string()), 2);
  EXPECT_EQ(ipsph("render " + run.string() + " --field speed"), 2);
}

}  // namespace
}  // namespace ipsph
