// Benchmarks of the SPH core: neighbour search and one WCSPH step, 2D and 3D, 10^4 and 10^5
// particles. Run: ./build/ipsph_bench --benchmark_filter='Neighbor|Wcsph'
#include <benchmark/benchmark.h>

#include "bench/bench_common.hpp"
#include "solvers/wcsph/time_step_wcsph.hpp"

namespace ipsph {

template <int Dim>
void BM_NeighborSearch(benchmark::State& state) {
  World<Dim> world = bench::water_block<Dim>(static_cast<int>(state.range(0)));
  CellGrid<Dim> grid;
  long pairs = 0;
  for (auto _ : state) {
    grid.build(world.fluid.position, world.support_radius());
    NeighborList list = grid.query(world.fluid.position, true);
    pairs = static_cast<long>(list.index.size());
    benchmark::DoNotOptimize(list.index.data());
  }
  state.counters["particles"] = world.fluid.size();
  state.counters["neighbors_per_particle"] = static_cast<double>(pairs) / world.fluid.size();
}

template <int Dim>
void BM_WcsphStep(benchmark::State& state) {
  World<Dim> world = bench::water_block<Dim>(static_cast<int>(state.range(0)), 1.0e6);
  WcsphSettings settings;
  TimeStepWcsph<Dim> wcsph(world, settings);
  const double dt = wcsph.stable_dt();
  double t = 0;
  for (auto _ : state) {
    wcsph.step(t, dt);
    t += dt;
  }
  state.counters["particles"] = world.fluid.size();
}

BENCHMARK(BM_NeighborSearch<2>)->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NeighborSearch<3>)->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WcsphStep<2>)->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WcsphStep<3>)->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond);

}  // namespace ipsph
