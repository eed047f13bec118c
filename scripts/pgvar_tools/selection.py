"""Which pgvar_bench benchmarks the performance history (scripts/bench-history) and the gate's
short subset (scripts/bench-regress --short) measure: every benchmark that
`pgvar_bench --benchmark_list_tests` reports, but those an exclusion names, with its reason: the
general ones below, and each env's own (envs/<env>/bench.json, history.exclude). A new env's
benchmarks are therefore measured from the commit that adds them; nothing lists them by hand.

    python3 scripts/bench_selection.py --list PGVAR_BENCH     the names, one a line
    python3 scripts/bench_selection.py --filter PGVAR_BENCH   a --benchmark_filter for exactly them
"""
import re
import subprocess
import sys

from . import manifests as manifests_mod

# (pattern searched in the name, why it is left out). The history is one point per env and layer
# on one thread; the gate's subset is the same set.
EXCLUSIONS = [
    (r"/threads:2\b", "two threads: on a shared 2-CPU machine the wall times are bimodal; "
                      "scripts/sweep-vs-bench checks the 2-thread throughput in CI"),
    (r"Group/.*/batch:(1|1024)/", "N = 1 and N = 1024 groups: the same code as N = 64, the sweep's batch size"),
    (r"Group/rtg:0/", "full-return groups: the same rollout as reward-to-go, with one sum less"),
    (r"Group/rtg:1/baseline:0/", "groups without a baseline: the baseline's group does the same and more"),
    (r"(RandomFloor|NormalsFloor)$", "the random-number floors: reference points of the reference run; "
                                     "the history has a reference workload of its own"),
    (r"BM_TrainIteration/.*(/batch:1/|/in_place:0)", "training's N = 1 and rebuilt-env iterations: the "
                                                      "before/after figures of the notes; N = 16 in place "
                                                      "is what pgvar train runs"),
]


def exclusions(manifests=None):
    """The general exclusions, then the envs' own."""
    if manifests is None:
        manifests = manifests_mod.load()
    return EXCLUSIONS + manifests_mod.exclusions(manifests)


def excluded(name, rules=None):
    """The reason `name` is left out, or None."""
    for pattern, why in (exclusions() if rules is None else rules):
        if re.search(pattern, name):
            return why
    return None


def selected(names, rules=None):
    """The names to measure, in the binary's order."""
    rules = exclusions() if rules is None else rules
    return [n for n in names if excluded(n, rules) is None]


def listed(binary, extra=()):
    """The binary's benchmarks, in its order, without the /iterations:N Google Benchmark adds to
    fixed-iteration ones."""
    out = subprocess.run([binary, *extra, "--benchmark_list_tests=true"], check=True, capture_output=True,
                         text=True).stdout
    return [re.sub(r"/iterations:\d+", "", line.strip()) for line in out.splitlines() if line.strip()]


def escape(name):
    """Only the regex's special characters: Google Benchmark's regex refuses escapes such as \\-
    (Python's re.escape writes them) and then matches nothing, silently."""
    return re.sub(r"([][().*+?^$|\\{}])", r"\\\1", name)


def exact_filter(names):
    """A --benchmark_filter regex that matches exactly these names (and nothing they prefix), with
    or without their /real_time suffix."""
    bare = [re.sub(r"/real_time$", "", n) for n in names]
    return "^(" + "|".join(escape(n) for n in bare) + ")(/iterations:[0-9]+)?(/real_time)?$"


def main(argv):
    if len(argv) != 3 or argv[1] not in ("--list", "--filter"):
        print(__doc__, file=sys.stderr)
        return 2
    try:
        names = selected(listed(argv[2]))
    except manifests_mod.ManifestError as e:
        print("bench_selection: error: %s" % e, file=sys.stderr)
        return 2
    if not names:
        print("bench_selection: no benchmark left in %s" % argv[2], file=sys.stderr)
        return 2
    if argv[1] == "--list":
        print("\n".join(names))
        return 0
    f = exact_filter(names)
    matched = listed(argv[2], ["--benchmark_filter=" + f])
    if sorted(matched) != sorted(names):  # a filter the binary reads otherwise would skip the gate
        print("bench_selection: the filter matches %d of the %d names in %s" % (len(matched), len(names), argv[2]),
              file=sys.stderr)
        return 2
    print(f)
    return 0
