#pragma once
// `ipsph render`: the frames of a finished run drawn to PNGs (app/render_frames.py, Debian's
// python3 with matplotlib) and, with ffmpeg, an MP4.

#include <string>

namespace ipsph {

struct RenderOptions {
  std::string run_dir;
  std::string mp4;                 // empty: PNGs only
  int png_every = 1;               // draw every N-th frame
  std::string field = "pressure";  // or "compression"
};

/// Writes RUN_DIR/render/frame_*.png (and the MP4). A folder that is not a run with frames
/// throws std::invalid_argument; a failing tool throws std::runtime_error. Returns the number
/// of PNGs.
int run_render(const RenderOptions& options);

}  // namespace ipsph
