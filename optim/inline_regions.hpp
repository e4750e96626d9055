#pragma once
// OpenMP parallel regions run on the calling thread, without a team, inside a scope whose
// regions would be teams of one anyway (optim/inline_regions.cpp says how and why).

namespace ipsph {

/// While one is alive on a thread, every GOMP_parallel call made on that thread (CHOLMOD's,
/// the BLAS's, this program's) runs the region's body directly on it. Only for scopes where
/// each region would get a team of one: there the result is the same, without the team's
/// set-up and the futex wake-up that libgomp makes at the end of every region. Opened on a
/// thread of a team of several, it does nothing (regions go to libgomp as before).
class InlineParallelRegions {
 public:
  InlineParallelRegions();
  ~InlineParallelRegions();
  InlineParallelRegions(const InlineParallelRegions&) = delete;
  InlineParallelRegions& operator=(const InlineParallelRegions&) = delete;

  /// Whether regions on this thread run inline now.
  static bool active();
  /// Regions run inline on this thread so far (for tests).
  static long count();

 private:
  bool previous_;
};

}  // namespace ipsph
