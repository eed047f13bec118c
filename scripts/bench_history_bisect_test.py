#!/usr/bin/python3
"""`bench-history find` is `git bisect run` (scripts/pgvar_tools/bisect.py), checked on a toy git
repository whose commits each hold a file saying how fast they are (no build of pgvar):
  - the first-parent bisection finds the commit that made it slow, and never tests a commit of a
    merged side branch (one of which is slow, then fixed again before the merge);
  - a commit that cannot be tested (the step exits 125) next to the culprit leaves both as
    candidates, as git reports them;
  - the worktree's HEAD is untouched (--no-checkout) and no bisection is left behind;
  - the step of bench-history (bisect-step) exits 0 / 1 / 125 / 128 for not slower / slower /
    untestable / a failed measurement, on the commit in BISECT_HEAD;
  - `bench-history find` end to end on a fake project (its pgvar_bench a shell script, one commit
    that does not configure): the builder, the gate's timing pass and compare.py, the bisection.
Run: /usr/bin/python3 scripts/bench_history_bisect_test.py  (ctest: bench_history_bisect).
"""
import argparse
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from fake_project import CMAKE_BROKEN, CMAKE_OK  # noqa: E402
from pgvar_tools import bisect, gate, history  # noqa: E402

STEP = r"""
sha=$(git rev-parse BISECT_HEAD)
echo "$sha" >> "$TESTED"
case $(git show "$sha:speed" | head -1) in slow) exit 1;; broken) exit 125;; *) exit 0;; esac
"""


def git(repo, *args):
    return subprocess.run(["git", "-C", repo, *args], check=True, capture_output=True, text=True).stdout.strip()


def commit(repo, speed, msg):
    with open(os.path.join(repo, "speed"), "w") as f:
        f.write(speed + "\n" + msg + "\n")
    git(repo, "add", "speed")
    git(repo, "commit", "-q", "-m", msg)
    return git(repo, "rev-parse", "HEAD")


def toy_repo(tmp, speeds):
    """main: c0 .. with the given speeds, a side branch (slow, then fast again) merged after c1."""
    repo = os.path.join(tmp, "repo")
    os.makedirs(repo)
    git(repo, "init", "-q", "-b", "main")
    git(repo, "config", "user.email", "t@example.invalid")
    git(repo, "config", "user.name", "test")
    shas = [commit(repo, speeds[0], "c0"), commit(repo, speeds[1], "c1")]
    git(repo, "checkout", "-q", "-b", "side")
    side = [commit(repo, "slow", "s0"), commit(repo, "fast", "s1")]
    git(repo, "checkout", "-q", "main")
    git(repo, "merge", "-q", "--no-ff", "-m", "merge side", "side")
    shas.append(git(repo, "rev-parse", "HEAD"))
    for i, s in enumerate(speeds[2:], 3):
        shas.append(commit(repo, s, f"c{i}"))
    return repo, shas, side


class Bisect(unittest.TestCase):
    def setUp(self):
        self.tmp_obj = tempfile.TemporaryDirectory(prefix="bench-bisect-test.")
        self.tmp = self.tmp_obj.name
        self.tested = os.path.join(self.tmp, "tested")
        self.env = dict(os.environ, TESTED=self.tested)

    def tearDown(self):
        self.tmp_obj.cleanup()

    def bisect(self, repo, good, bad):
        head = git(repo, "rev-parse", "HEAD")
        r = bisect.run_bisect(repo, good, bad, ["sh", "-c", STEP], env=self.env)
        self.assertEqual(git(repo, "rev-parse", "HEAD"), head, "HEAD untouched")
        self.assertFalse(os.path.exists(os.path.join(repo, ".git", "BISECT_LOG")), "no bisection left behind")
        tested = []
        if os.path.exists(self.tested):
            with open(self.tested) as f:
                tested = f.read().split()
        return r, tested

    def test_first_parent_finds_the_culprit(self):
        # c0 c1 merge c3 c4 c5 c6 c7: slow from c5 on.
        repo, shas, side = toy_repo(self.tmp, ["fast", "fast", "fast", "fast", "slow", "slow", "slow"])
        r, tested = self.bisect(repo, shas[0], shas[-1])
        self.assertEqual(r["culprit"], shas[5], r["output"])
        self.assertFalse(set(tested) & set(side), "a side branch's commit was tested")
        self.assertLessEqual(len(tested), 3)

    def test_an_untestable_neighbour_leaves_two_candidates(self):
        repo, shas, _ = toy_repo(self.tmp, ["fast", "fast", "fast", "broken", "slow", "slow"])
        r, _ = self.bisect(repo, shas[0], shas[-1])
        self.assertIsNone(r["culprit"])
        self.assertEqual(sorted(r["candidates"]), sorted([shas[4], shas[5]]), r["output"])

    def test_the_culprit_is_bad_itself(self):
        repo, shas, _ = toy_repo(self.tmp, ["fast", "fast", "fast", "slow"])
        r, _ = self.bisect(repo, shas[0], shas[-1])
        self.assertEqual(r["culprit"], shas[-1], r["output"])


class Step(unittest.TestCase):
    """bench-history bisect-step's exit status, with the build and the gate replaced."""

    def test_exit_codes(self):
        with tempfile.TemporaryDirectory(prefix="bench-bisect-step.") as tmp:
            repo, shas, _ = toy_repo(tmp, ["fast", "fast", "fast", "slow"])
            git(repo, "bisect", "start", "--no-checkout", shas[-1], shas[0])
            saved = (bisect.slower, bisect._good_binary, history.builder, history.git, os.getcwd())
            try:
                os.chdir(repo)
                history.builder = lambda jobs: None
                history.git = lambda *a, **k: git(repo, *a)
                bisect._good_binary = lambda build, good, bench: "good-binary"
                args = argparse.Namespace(good=shas[0], benchmark="BM_X", threshold=10.0, jobs=1)
                seen = []
                for verdict, code in ((True, 1), (False, 0), (None, 125)):
                    def fake(build, gbin, sha, bench, threshold, log_dir, verdict=verdict):
                        seen.append(sha)
                        return verdict, "canned"
                    bisect.slower = fake
                    self.assertEqual(bisect.cmd_step(args), code)
                def failing(*a):
                    raise gate.GateError("compare.py failed")
                bisect.slower = failing
                self.assertEqual(bisect.cmd_step(args), 128)
                self.assertEqual(set(seen), {git(repo, "rev-parse", "BISECT_HEAD")})
            finally:
                bisect.slower, bisect._good_binary, history.builder, history.git, cwd = saved
                os.chdir(cwd)
                subprocess.run(["git", "-C", repo, "bisect", "reset"], capture_output=True)


FAKE_BENCH = r"""#!/bin/sh
TIME=@TIME@
for a; do [ "$a" = --benchmark_list_tests=true ] && { echo BM_FakeStep; echo BM_Other; exit 0; }; done
echo '{"context": {"date": "x", "num_cpus": 1, "mhz_per_cpu": 1, "library_build_type": "release"}, "benchmarks": ['
sep=
for n in BM_FakeStep BM_Other; do
  printf '%s{"name": "%s", "run_name": "%s", "run_type": "iteration", "repetitions": 1, "repetition_index": 0, "threads": 1, "iterations": 1000, "cpu_time": %s, "real_time": %s, "time_unit": "ns"}' "$sep" $n $n $TIME $TIME
  sep=,
  TIME=$((TIME + 1))
done
echo ']}'
"""


class FindEndToEnd(unittest.TestCase):
    """bench-history find on a fake project: each commit's pgvar_bench a shell script timing
    BM_FakeStep at 1000 ns, or 2000 from the culprit on; one commit does not configure."""

    def test_find(self):
        import shutil
        with tempfile.TemporaryDirectory(prefix="bench-find-test.") as tmp:
            repo = os.path.join(tmp, "repo")
            os.makedirs(os.path.join(repo, "scripts"))
            os.makedirs(os.path.join(repo, "bench"))
            git(repo, "init", "-q", "-b", "main")
            git(repo, "config", "user.email", "t@example.invalid")
            git(repo, "config", "user.name", "test")
            shutil.copy2(os.path.join(HERE, "bench-history"), os.path.join(repo, "scripts"))
            shutil.copytree(os.path.join(HERE, "pgvar_tools"), os.path.join(repo, "scripts", "pgvar_tools"),
                            ignore=shutil.ignore_patterns("__pycache__"))
            with open(os.path.join(repo, ".gitignore"), "w") as f:
                f.write("scripts/\n")
            shas = []
            for i, (t, cmake) in enumerate([(1000, CMAKE_OK), (1000, CMAKE_BROKEN), (1000, CMAKE_OK),
                                            (2000, CMAKE_OK), (2000, CMAKE_OK), (2000, CMAKE_OK)]):
                with open(os.path.join(repo, "CMakeLists.txt"), "w") as f:
                    f.write(cmake + f"# {i}\n")
                with open(os.path.join(repo, "bench", "pgvar_bench"), "w") as f:
                    f.write(FAKE_BENCH.replace("@TIME@", str(t)))
                git(repo, "add", "-A", ".gitignore", "CMakeLists.txt", "bench")
                git(repo, "commit", "-q", "-m", f"c{i}")
                shas.append(git(repo, "rev-parse", "HEAD"))
            env = dict(os.environ, PGVAR_HISTORY_CACHE=os.path.join(tmp, "cache"))
            p = subprocess.run([sys.executable, os.path.join(repo, "scripts", "bench-history"), "find", shas[0],
                                shas[-1], "BM_FakeStep"], capture_output=True, text=True, env=env)
            out = p.stdout + p.stderr
            self.assertEqual(p.returncode, 0, out)
            self.assertIn(f"first slower commit: {shas[3][:12]} c3", out)
            self.assertIn("SLOWER than GOOD", out)
            self.assertEqual(git(repo, "worktree", "list").count("\n"), 1, "one worktree besides the repository")
            # BAD not slower than GOOD: exit 1, nothing bisected.
            p = subprocess.run([sys.executable, os.path.join(repo, "scripts", "bench-history"), "find", shas[0],
                                shas[1], "BM_FakeStep"], capture_output=True, text=True, env=env)
            self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
            self.assertIn("nothing to bisect", p.stdout)


if __name__ == "__main__":
    unittest.main(verbosity=1)
