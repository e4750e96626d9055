// The test binary's main: GoogleTest, with MPI and hypre finalized at exit for the tests that
// reach the pcg linear solve (optim/parallel_runtime.hpp; they start on first use).
#include <gtest/gtest.h>

#include "optim/parallel_runtime.hpp"

int main(int argc, char** argv) {
  const ipsph::ParallelRuntime parallel_runtime;
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
