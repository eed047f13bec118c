"""Which pgvar_bench benchmarks the performance history (scripts/bench-history) and the CI gate's
short subset (scripts/bench-regress --short) measure: every benchmark that
`pgvar_bench --benchmark_list_tests` reports, but those an exclusion below names, with its reason.
A new env's benchmarks are therefore measured from the commit that adds them; nothing lists them
by hand.

    python3 scripts/bench_selection.py --list PGVAR_BENCH     the names, one a line
    python3 scripts/bench_selection.py --filter PGVAR_BENCH   a --benchmark_filter for exactly them
"""
import re
import subprocess
import sys

# (pattern searched in the name, why it is left out). The history is one point per env and layer
# on one thread; the gate's subset is the same set.
EXCLUSIONS = [
    (r"/threads:2\b", "two threads: on a shared 2-CPU machine the wall times are bimodal; "
                      "scripts/sweep-vs-bench checks the 2-thread throughput in CI"),
    (r"Group/.*/batch:(1|1024)/", "N = 1 and N = 1024 groups: the same code as N = 64, the sweep's batch size"),
    (r"Group/rtg:0/", "full-return groups: the same rollout as reward-to-go, with one sum less"),
    (r"Group/rtg:1/baseline:0/", "groups without a baseline: the baseline's group does the same and more"),
    (r"/profiling:1", "Box2D with its own timers on: the cost pgvar avoids, a reference run figure"),
    (r"/policy:1", "the Gaussian cart-pole policy: the softmax one is the default; both are in the reference run"),
    (r"(RandomFloor|NormalsFloor)$", "the random-number floors: reference points of the reference run; "
                                     "the history has a reference workload of its own"),
]


def excluded(name):
    """The reason `name` is left out, or None."""
    for pattern, why in EXCLUSIONS:
        if re.search(pattern, name):
            return why
    return None


def selected(names):
    """The names to measure, in the binary's order."""
    return [n for n in names if excluded(n) is None]


def listed(binary):
    out = subprocess.run([binary, "--benchmark_list_tests=true"], check=True, capture_output=True,
                         text=True).stdout
    return [line.strip() for line in out.splitlines() if line.strip()]


def exact_filter(names):
    """A --benchmark_filter regex that matches exactly these names (and nothing they prefix), with
    or without their /real_time suffix."""
    bare = [re.sub(r"/real_time$", "", n) for n in names]
    # Only the regex's special characters: Google Benchmark's regex refuses escapes such as \-
    # (Python's re.escape writes them) and then matches nothing, silently.
    special = re.compile(r"([][().*+?^$|\\{}])")
    return "^(" + "|".join(special.sub(r"\\\1", n) for n in bare) + ")(/iterations:[0-9]+)?(/real_time)?$"


def main(argv):
    if len(argv) != 3 or argv[1] not in ("--list", "--filter"):
        print(__doc__, file=sys.stderr)
        return 2
    names = selected(listed(argv[2]))
    if not names:
        print("bench_selection: no benchmark left in %s" % argv[2], file=sys.stderr)
        return 2
    if argv[1] == "--list":
        print("\n".join(names))
        return 0
    f = exact_filter(names)
    matched = subprocess.run([argv[2], "--benchmark_list_tests=true", "--benchmark_filter=" + f],
                             capture_output=True, text=True).stdout.split()
    if sorted(matched) != sorted(names):  # a filter the binary reads otherwise would skip the gate
        print("bench_selection: the filter matches %d of the %d names in %s" % (len(matched), len(names), argv[2]),
              file=sys.stderr)
        return 2
    print(f)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
