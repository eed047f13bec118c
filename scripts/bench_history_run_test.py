#!/usr/bin/python3
"""The bookkeeping of `scripts/bench-history run`, on a throwaway git repository, no pgvar build.

The repository (in a temp dir) holds a few commits of a fake project: a CMakeLists.txt with no
compiler (project NONE) whose pgvar_bench is a shell script answering as Google Benchmark does
(--benchmark_list_tests, --benchmark_format=json); one commit has no pgvar_bench, one does not
configure. The real bench-history and its package (pgvar_tools) are copied into the
repository's scripts/ (the package finds its ROOT from its own path) with a stub setup.sh (no apt) and a stub reference workload (a tiny C++
program printing one benchmark's JSON), and run as a subprocess with its cache in the temp dir:
its Builder, measure, append and skip logic run unchanged. Checked:
  - every commit of the range is recorded, one complete JSON line each, the build status
    (ok / failed / no_bench) as the commit gives it, ratios to the reference as expected;
  - a second run over the same range records nothing (file byte-for-byte unchanged); the same
    commits on another machine are recorded; --force records a commit again;
  - a crash mid-run (SIGKILL while measuring) and an exception (SIGINT: KeyboardInterrupt) leave
    the earlier lines intact and no half line, and the next run resumes;
  - a benchmark printing garbage is recorded as run_failed, and the run goes on;
  - append_record writes each record with one write(2) of the whole line, and gives a record
    its own line after a file whose last line has no newline.
Run: /usr/bin/python3 scripts/bench_history_run_test.py  (ctest: bench_history_run).
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from fake_project import CMAKE_BROKEN, CMAKE_NO_BENCH, CMAKE_OK  # noqa: E402
SCRIPT = os.path.join(HERE, "bench-history")

FAKE_NAMES = ["BM_BanditEnvStep", "BM_ChainEnvStep", "BM_BanditGroup/rtg:0/baseline:0/batch:64/threads:2/real_time"]
REF_NS = 1000.0

# A shell script, not Python: run starts it 4 times a commit, under nice, on a busy machine.
FAKE_BENCH = r"""#!/bin/sh
LABEL=@LABEL@ TIME=@TIME@ NAMES="@NAMES@"
for a; do [ "$a" = --benchmark_list_tests=true ] && { printf '%s\n' $NAMES; exit 0; }; done
if [ "$FAKE_BENCH_HANG" = "$LABEL" ]; then : > "$FAKE_BENCH_HANG_FILE"; sleep 60; fi  # killed here
if [ "$FAKE_BENCH_GARBAGE" = "$LABEL" ]; then echo '{"benchmarks": ['; exit 0; fi
filt=.
for a; do case $a in --benchmark_filter=*) filt=${a#--benchmark_filter=};; esac; done
sep= out=
for n in $NAMES; do
  if printf '%s\n' "$n" | grep -Eq "$filt"; then
    out="$out$sep{\"name\": \"$n\", \"run_type\": \"iteration\", \"cpu_time\": $TIME, \"real_time\": $TIME, \"time_unit\": \"ns\"}"
    sep=", "
  fi
done
echo "{\"benchmarks\": [$out]}"
"""


REF_CPP = r"""#include <cstdio>
int main() {
  std::printf("{\"benchmarks\": [{\"name\": \"BM_HistoryReference\", \"run_type\": \"iteration\", "
              "\"cpu_time\": %g, \"real_time\": %g, \"time_unit\": \"ns\"}]}\n", %REF%, %REF%);
}
""".replace("%REF%", repr(REF_NS))

FAILS = []


def check(cond, what):
    print(f"  {'ok  ' if cond else 'FAIL'} {what}", flush=True)
    if not cond:
        FAILS.append(what)
    return cond


def sh(repo, *args):
    return subprocess.run(["git", "-C", repo, *args], check=True, capture_output=True, text=True).stdout.strip()


def commit(repo, label, cmake, bench_time=None):
    with open(os.path.join(repo, "CMakeLists.txt"), "w") as f:
        f.write(cmake)
    os.makedirs(os.path.join(repo, "bench"), exist_ok=True)
    with open(os.path.join(repo, "bench", "pgvar_bench"), "w") as f:
        f.write(FAKE_BENCH.replace("@LABEL@", label).replace("@NAMES@", " ".join(FAKE_NAMES))
                .replace("@TIME@", repr(bench_time or 0.0)))
    sh(repo, "add", "-A", "CMakeLists.txt", "bench")
    sh(repo, "commit", "-q", "-m", label)
    return sh(repo, "rev-parse", "HEAD")


def make_repo(tmp):
    repo = os.path.join(tmp, "repo")
    os.makedirs(os.path.join(repo, "scripts"))
    sh(repo, "init", "-q", "-b", "main")
    sh(repo, "config", "user.email", "t@example.invalid")
    sh(repo, "config", "user.name", "test")
    shutil.copy2(SCRIPT, os.path.join(repo, "scripts", "bench-history"))
    shutil.copytree(os.path.join(HERE, "pgvar_tools"), os.path.join(repo, "scripts", "pgvar_tools"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    with open(os.path.join(repo, "scripts", "setup.sh"), "w") as f:
        f.write("pgvar_install_missing() { :; }\n")
    with open(os.path.join(repo, "scripts", "bench_history_ref.cpp"), "w") as f:
        f.write(REF_CPP)
    with open(os.path.join(repo, ".gitignore"), "w") as f:
        f.write("scripts/\n")
    sh(repo, "add", ".gitignore")
    shas = {"c1": commit(repo, "c1", CMAKE_NO_BENCH)}
    shas["c2"] = commit(repo, "c2", CMAKE_OK, 2000.0)
    shas["c3"] = commit(repo, "c3", CMAKE_BROKEN, 2000.0)
    shas["c4"] = commit(repo, "c4", CMAKE_OK, 2000.0)
    return repo, shas


def run(repo, env, *args, machine="machine-a", extra_env=None, background=False):
    """bench-history run ARGS as a subprocess; background: a Popen in a session of its own."""
    e = dict(env, PGVAR_HISTORY_MACHINE=machine, **(extra_env or {}))
    cmd = ["/usr/bin/python3", os.path.join(repo, "scripts", "bench-history"), "run", *args]
    if background:
        return subprocess.Popen(cmd, env=e, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
    t = time.time()
    p = subprocess.run(cmd, env=e, capture_output=True, text=True)
    print(f"    [{time.time() - t:.1f} s]")
    return p


def raw(path):
    return open(path, "rb").read() if os.path.exists(path) else b""


def lines_ok(data):
    """True when data is whole JSON lines, each an object with the run's keys."""
    if data and not data.endswith(b"\n"):
        return False
    for line in data.decode().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            return False
        if not all(k in rec for k in ("commit", "build", "machine", "run_date", "benchmarks")):
            return False
    return True


def records(path):
    return [json.loads(l) for l in raw(path).decode().splitlines()]


def test_run(tmp):
    repo, shas = make_repo(tmp)
    hist = os.path.join(tmp, "history.jsonl")
    env = dict(os.environ, PGVAR_HISTORY_CACHE=os.path.join(tmp, "cache"))
    env.pop("FAKE_BENCH_HANG", None)
    env.pop("FAKE_BENCH_GARBAGE", None)
    base = ["--history", hist, "--rounds", "3", "--min-time", "0.01"]
    every = f"..{shas['c4']}"

    print("run ..c4 on an empty history:")
    p = run(repo, env, every, *base)
    if not check(p.returncode == 0, f"exit 0 (got {p.returncode})"):
        print(p.stdout + p.stderr)
    recs = records(hist)
    check(lines_ok(raw(hist)), "whole JSON lines")
    check([r["commit"] for r in recs] == [shas[c] for c in ("c1", "c2", "c3", "c4")],
          "one record per commit, in order")
    check([r["build"] for r in recs] == ["no_bench", "ok", "failed", "ok"],
          f"build status no_bench, ok, failed, ok (got {[r['build'] for r in recs]})")
    check(all(r["benchmarks"] == {} for r in recs if r["build"] != "ok"), "no benchmarks where no build")
    ok = [r for r in recs if r["build"] == "ok"]
    check(all(sorted(r["benchmarks"]) == ["BM_BanditEnvStep", "BM_ChainEnvStep"] for r in ok),
          "the selected benchmarks only, the fake's 2-thread one left out (bench_selection.py)")
    check(all(abs(b["ratio_min"] - 2.0) < 1e-9 and b["repetitions"] == 3
              for r in ok for b in r["benchmarks"].values()), "ratio_min 2000 ns / 1000 ns, 3 rounds")
    check(all(r["missing"] == [] for r in ok),
          "nothing missing: every commit's binary has what the earlier ones measured")
    before = raw(hist)

    print("the same range again:")
    p = run(repo, env, every, *base)
    check(p.returncode == 0 and raw(hist) == before, "nothing recorded, the file unchanged")
    check(p.stdout.count("already recorded on this machine, skipped") == 4, "four commits skipped")

    print("c4 with --force:")
    p = run(repo, env, shas["c4"], "--force", *base)
    check(p.returncode == 0 and raw(hist).startswith(before), "earlier lines intact")
    new = records(hist)[len(recs):]
    check([r["commit"] for r in new] == [shas["c4"]] and new[0]["build"] == "ok", "c4 recorded once more")
    before = raw(hist)

    print("c4 on another machine:")
    p = run(repo, env, shas["c4"], *base, machine="machine-b")
    new = records(hist)[5:]
    check(p.returncode == 0 and raw(hist).startswith(before) and [r["commit"] for r in new] == [shas["c4"]],
          "c4 recorded for machine-b (not skipped)")
    check(new and new[0]["machine"]["id"] != recs[-1]["machine"]["id"], "under another machine id")
    before = raw(hist)

    for sig, what in ((signal.SIGKILL, "a crash"), (signal.SIGINT, "an exception (Ctrl-C)")):
        print(f"{what} mid-run (machine-c, ..c4, {sig.name} while measuring c4):")
        hang = os.path.join(tmp, f"hanging-{sig.name}")
        p = run(repo, env, every, *base, machine="machine-c", background=True,
                extra_env=dict(FAKE_BENCH_HANG="c4", FAKE_BENCH_HANG_FILE=hang))
        deadline = time.time() + 30
        while not os.path.exists(hang) and p.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        hung = check(os.path.exists(hang), "the run reached c4")
        os.kill(p.pid, sig)  # bench-history alone: SIGINT raises KeyboardInterrupt in it
        try:
            rc = p.wait(timeout=20)
        finally:
            os.killpg(p.pid, signal.SIGKILL)  # the fake benchmark's sleep
        check(rc != 0, f"the run died (exit {rc})")
        data = raw(hist)
        check(data.startswith(before) and lines_ok(data), "earlier lines intact, whole lines only")
        check(hung and [r["commit"] for r in records(hist)[6:]] == [shas[c] for c in ("c1", "c2", "c3")],
              "c1, c2, c3 recorded (by the first run), c4 not")
        before = data

    print("the run resumed:")
    p = run(repo, env, every, *base, machine="machine-c")
    data = raw(hist)
    check(p.returncode == 0 and data.startswith(before) and lines_ok(data), "earlier lines intact")
    check([r["commit"] for r in records(hist)[9:]] == [shas["c4"]], "c4 recorded, c1-c3 skipped")
    before = data

    print("c2's benchmark prints half a JSON document (machine-d, c1..c4):")
    p = run(repo, env, f"{shas['c1']}..{shas['c4']}", *base, machine="machine-d",
            extra_env=dict(FAKE_BENCH_GARBAGE="c2"))
    new = records(hist)[10:]
    check(p.returncode == 0 and raw(hist).startswith(before) and lines_ok(raw(hist)),
          f"the run goes on (exit {p.returncode}), earlier lines intact")
    check([(r["commit"], r["build"]) for r in new] == [(shas["c2"], "run_failed"), (shas["c3"], "failed"),
                                                        (shas["c4"], "ok")],
          f"c2 recorded as run_failed, c3 failed, c4 ok (got {[r['build'] for r in new]})")
    check(bool(new) and "JSON" in new[0].get("error", "") and new[0]["benchmarks"] == {},
          "with the error, no benchmarks")


def test_append(tmp):
    sys.path.insert(0, HERE)
    from pgvar_tools import history as bh
    path = os.path.join(tmp, "append.jsonl")
    print("append_record:")
    writes, real_write = [], os.write
    def spy(fd, data):
        writes.append(bytes(data))
        return real_write(fd, data)
    os.write = spy
    try:
        recs = [dict(commit=f"{i:040x}", pad="x" * (i * 50000)) for i in range(3)]
        for r in recs:
            bh.append_record(path, r)
    finally:
        os.write = real_write
    check(len(writes) == 3 and all(w.endswith(b"\n") and w.count(b"\n") == 1 and json.loads(w) == r
                                   for w, r in zip(writes, recs)),
          "one write(2) of the whole line per record (lines up to 100 kB)")
    check(raw(path) == b"".join(writes), "the file is those lines")
    with open(path, "ab") as f:
        f.write(b'{"commit": "hand-edited, no newline"}')
    bh.append_record(path, dict(commit="after"))
    check(raw(path).endswith(b'"hand-edited, no newline"}\n{"commit":"after"}\n'),
          "after a last line with no newline, the record gets its own line")


def main():
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="bench-history-run-test.") as tmp:
        test_run(tmp)
        test_append(tmp)
    print(f"{'ok' if not FAILS else f'FAILED ({len(FAILS)})'} ({time.time() - t0:.1f} s)")
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
