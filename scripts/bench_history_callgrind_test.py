#!/usr/bin/python3
"""callgrind_counts of scripts/bench-history (pgvar_tools/callgrind.py) on a tiny Google Benchmark binary, under valgrind.

The binary has the two shapes of pgvar's benchmark functions: BM_Plain(benchmark::State&), and
BM_WithCase(benchmark::State&, const Case&) registered with RegisterBenchmark(name, fn, case)
(as BM_Sweep is), each doing its work in a lambda called through std::function (as the Group
benchmarks do). Callgrind collects inside the function named by --toggle-collect, and toggles
again on entering any other function that matches: a pattern that misses the second shape
gives 0 (the benchmark silently has no Ir), one that also matches the lambda's symbols (which
carry the enclosing function's name) stops counting inside the lambda. The counts must cover
the lambda's loop (>= 1000 instructions an iteration), grow with the work (BM_WithCase loops
twice as long), and be the same on a second run (instruction counts are deterministic).
Skipped (exit 0, said so) without valgrind or Google Benchmark.
Run: /usr/bin/python3 scripts/bench_history_callgrind_test.py  (ctest: bench_history_callgrind).
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))

SOURCE = r"""#include <cstring>
#include <functional>
#include <benchmark/benchmark.h>
namespace fake {
namespace {
struct Case { int n; };
// The work in a lambda called through std::function, as the Group benchmarks do: its symbols
// (operator(), _M_invoke) carry the enclosing function's name.
__attribute__((noinline)) void Call(const std::function<void()>& f) { f(); }
void BM_Plain(benchmark::State& state) {
  for (auto _ : state) {
    int t = 0;
    Call([&] { for (int i = 0; i < 1000; ++i) benchmark::DoNotOptimize(t += i); });
  }
}
void BM_WithCase(benchmark::State& state, const Case& c) {
  for (auto _ : state) {
    int t = 0;
    Call([&] { for (int i = 0; i < c.n; ++i) benchmark::DoNotOptimize(t += i); });
  }
}
const Case kCase{2000};
}  // namespace
}  // namespace fake
int main(int argc, char** argv) {  // --pgvar_fixed accepted, as pgvar_bench does
  int n = 0;
  for (int i = 0; i < argc; ++i) if (std::strcmp(argv[i], "--pgvar_fixed") != 0) argv[n++] = argv[i];
  argc = n;
  benchmark::RegisterBenchmark("BM_Plain", fake::BM_Plain)->Iterations(10);
  benchmark::RegisterBenchmark("BM_WithCase/case:a", fake::BM_WithCase, fake::kCase)->Iterations(10);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
}
"""


def main():
    t0 = time.time()
    if not shutil.which("valgrind"):
        print("skipped: no valgrind")
        return 0
    sys.path.insert(0, HERE)
    from pgvar_tools import history as bh
    with tempfile.TemporaryDirectory(prefix="bench-history-cg-test.") as tmp:
        src, binary = os.path.join(tmp, "b.cpp"), os.path.join(tmp, "b")
        open(src, "w").write(SOURCE)
        p = subprocess.run(["c++", "-std=c++20", "-O2", "-o", binary, src, "-lbenchmark", "-lpthread"],
                           capture_output=True, text=True)
        if p.returncode != 0:
            print(f"skipped: cannot build a Google Benchmark binary:\n{p.stderr[-500:]}")
            return 0
        names = ["BM_Plain", "BM_WithCase/case:a"]
        first = bh.callgrind_counts(binary, names)
        second = bh.callgrind_counts(binary, names)
    print(f"counts: {first}; again: {second}")
    ok = True
    for name in names:
        good = first.get(name, 0) >= 10 * 1000  # 10 iterations of >= 1000 instructions
        print(f"  {'ok  ' if good else 'FAIL'} {name}: an instruction count, the lambda's work included")
        ok &= good
    if ok:
        more = first["BM_WithCase/case:a"] > 1.5 * first["BM_Plain"]
        print(f"  {'ok  ' if more else 'FAIL'} BM_WithCase (2000 a loop) counts > 1.5 x BM_Plain (1000)")
        same = first == second
        print(f"  {'ok  ' if same else 'FAIL'} the same counts on a second run")
        ok &= more and same
    print(f"{'ok' if ok else 'FAILED'} ({time.time() - t0:.1f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
