// What this machine can do at most, for docs/benchmarks.md's estimate of the step's limit: the
// memory bandwidth of a streamed triad at working sets from L2 to DRAM, a random read, and the
// latency of a dependent chain of double-precision multiply-adds (the shape of the dissipative
// sweep).
//
//   BM_Triad/bytes          a[k] = b[k] + s c[k] over three arrays of `bytes` in all, one
//                           thread; bytes_per_second counts 24 bytes per element (two reads,
//                           one write; the write-allocate read is not counted, as STREAM does)
//   BM_TriadThreads/bytes/t the same triad split among t OpenMP threads, each on its own part
//                           (written first by that thread): whether two cores together stream
//                           more than one (a phase bound by bandwidth speeds up only if so)
//   BM_DependentFma         x = x * y + z repeated: the latency of one multiply-add (ns per
//                           operation; a multiply then an add in the project's generic x86-64
//                           build, which has no FMA instruction)
//   BM_IndependentFma       eight independent chains: how many multiply-adds the core overlaps
//                           (eight times the dependent rate where it overlaps them all)
//   BM_GatheredRead/bytes   sum over an array read in a random order of 64-byte records: what
//                           a neighbour slot's random access to its partner's data costs
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

#include <omp.h>

namespace {

void BM_Triad(benchmark::State& state) {
  const auto bytes = static_cast<std::size_t>(state.range(0));
  const std::size_t n = bytes / (3 * sizeof(double));
  std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  const double s = 0.5;
  for (auto _ : state) {
    for (std::size_t k = 0; k < n; ++k)
      a[k] = b[k] + s * c[k];
    benchmark::DoNotOptimize(a.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(n * 3 * sizeof(double)));
}
// 768 KiB (L2), 24 MiB, 192 MiB, 1.5 GiB (beyond any cache the machine reports).
BENCHMARK(BM_Triad)->Arg(768 << 10)->Arg(24 << 20)->Arg(192 << 20)->Arg(1536 << 20);

void BM_TriadThreads(benchmark::State& state) {
  const auto bytes = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const std::size_t n = bytes / (3 * sizeof(double));
  // Not std::vector: its constructor would write every page from this thread.
  const auto a = std::make_unique_for_overwrite<double[]>(n);
  const auto b = std::make_unique_for_overwrite<double[]>(n);
  const auto c = std::make_unique_for_overwrite<double[]>(n);
  const auto range = [&](int t) {
    return std::pair{n * static_cast<std::size_t>(t) / static_cast<std::size_t>(threads),
                     n * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(threads)};
  };
#pragma omp parallel num_threads(threads)
  {
    const auto [lo, hi] = range(omp_get_thread_num());
    for (std::size_t k = lo; k < hi; ++k) {
      a[k] = 0.0;
      b[k] = 1.0;
      c[k] = 2.0;
    }
  }
  const double s = 0.5;
  for (auto _ : state) {
#pragma omp parallel num_threads(threads)
    {
      const auto [lo, hi] = range(omp_get_thread_num());
      for (std::size_t k = lo; k < hi; ++k)
        a[k] = b[k] + s * c[k];
    }
    benchmark::DoNotOptimize(a.get());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(n * 3 * sizeof(double)));
}
// The working sets of BM_Triad, on one and two threads (wall-clock time: the threads together).
BENCHMARK(BM_TriadThreads)->ArgsProduct({{768 << 10, 24 << 20, 1536 << 20}, {1, 2}})->UseRealTime();

constexpr int fma_chain = 1 << 16;

void BM_DependentFma(benchmark::State& state) {
  double x = 1.0;
  const double y = 0.999999, z = 1e-6;
  for (auto _ : state) {
    for (int k = 0; k < fma_chain; ++k)
      x = x * y + z;
    benchmark::DoNotOptimize(x);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * fma_chain);
}
BENCHMARK(BM_DependentFma);

void BM_IndependentFma(benchmark::State& state) {
  double x[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  const double y = 0.999999, z = 1e-6;
  for (auto _ : state) {
    for (int k = 0; k < fma_chain; ++k) {
      for (double& v : x)
        v = v * y + z;
    }
    benchmark::DoNotOptimize(x);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * fma_chain * 8);
}
BENCHMARK(BM_IndependentFma);

struct alignas(64) Record {
  double value[8];
};

void BM_GatheredRead(benchmark::State& state) {
  const auto bytes = static_cast<std::size_t>(state.range(0));
  const std::size_t n = bytes / sizeof(Record);
  std::vector<Record> records(n);
  for (std::size_t k = 0; k < n; ++k)
    records[k].value[0] = static_cast<double>(k);
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::shuffle(order.begin(), order.end(), std::mt19937(1));
  for (auto _ : state) {
    double sum = 0.0;
    for (const std::uint32_t k : order)
      sum += records[k].value[0];
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(n));
}
BENCHMARK(BM_GatheredRead)->Arg(512 << 10)->Arg(8 << 20)->Arg(64 << 20)->Arg(1024 << 20);

} // namespace

BENCHMARK_MAIN();
