"""A commit's pgvar_bench, built in a git worktree: the one way the gate (its base) and the
history (every commit it measures, and find's) build a commit.

    builder = Builder(cache="build-base", jobs=2)
    status, binary, facts = builder.build(sha)          # status: ok | failed | no_bench

The worktree is one fixed path, CACHE/wt, checked out at each commit in turn, and the build
directory is CACHE/wt/build: the layout of the working tree's own build/ relative to its sources,
so that ccache (CCACHE_BASEDIR, paths hashed relative to the build directory) hits across commits
and with the working tree's build on every file a commit left alone. The configure step sees no
git (GIT_DIR points nowhere): the commit id compiled in is then "unknown" in every build, the same
compile definitions for every commit. Release, only the pgvar_bench target, no tests. The binary
is kept in CACHE/<sha12>-<flavour>/ with facts.json (compiler, flags, build time); a commit
without pgvar_bench is marked NO_BENCH there, one that does not build FAILED (when
remember_failures: the history; the gate tries again). Flavours: native (-march=native, timing)
and generic (no -march=native: valgrind 3.19 cannot run AVX-512). One build at a time per cache
(an flock on CACHE/lock).
"""
import datetime
import fcntl
import json
import os
import re
import shutil
import subprocess

from . import ROOT

FLAVOURS = ("native", "generic")


def git(*args, root=ROOT, check=True):
    return subprocess.run(["git", "-C", root, *args], check=check, capture_output=True,
                          text=True).stdout.strip()


def has_bench(sha, root=ROOT):
    """Whether the commit has a pgvar_bench target: a bench/ folder and CMakeLists.txt naming it."""
    tree = subprocess.run(["git", "-C", root, "cat-file", "-e", f"{sha}:bench"], capture_output=True)
    cml = subprocess.run(["git", "-C", root, "show", f"{sha}:CMakeLists.txt"], capture_output=True, text=True)
    return tree.returncode == 0 and "pgvar_bench" in cml.stdout


def has_fixed_workload(sha, root=ROOT):
    """Whether the commit's pgvar_bench has --pgvar_fixed (the fixed workload callgrind counts)."""
    return subprocess.run(["git", "-C", root, "grep", "-q", "-e", "--pgvar_fixed", sha, "--", "bench", "envs"],
                          capture_output=True).returncode == 0


def ccache_flags():
    return ["-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"] if shutil.which("ccache") else []


def cmake_commands(src, build, flavour, jobs, ccache=True):
    """The configure and build command lines of pgvar_bench, Release, no tests."""
    if flavour not in FLAVOURS:
        raise ValueError(f"flavour {flavour!r}: expected one of {FLAVOURS}")
    configure = ["cmake", "-S", src, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DPGVAR_BUILD_TESTS=OFF",
                 f"-DPGVAR_NATIVE={'ON' if flavour == 'native' else 'OFF'}"]
    if ccache:
        configure.append("-DCMAKE_CXX_COMPILER_LAUNCHER=ccache")
    return [configure, ["cmake", "--build", build, "-j", str(jobs), "--target", "pgvar_bench"]]


def ccache_env(cache, root=ROOT, env=None):
    """The environment of a build under `cache`: paths hashed relative to the build directory
    from the repository down (or from the cache, when it is elsewhere)."""
    env = dict(os.environ if env is None else env)
    inside = os.path.commonpath([os.path.abspath(cache), root]) == root
    env.update(CCACHE_BASEDIR=root if inside else os.path.abspath(cache), CCACHE_NOHASHDIR="1")
    return env


def compiler_version(cxx="c++"):
    try:
        return subprocess.run([cxx, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (OSError, IndexError):
        return "?"


def nice(cmd):
    return ["nice", "-n", "19", *cmd]


class Builder:
    """Builds pgvar_bench of commits of `root` in CACHE/wt; see the module's comment."""

    def __init__(self, cache, jobs=None, root=ROOT, niced=False, remember_failures=True, keep=None,
                 log=None):
        self.cache, self.root = os.path.abspath(cache), root
        self.jobs = jobs or os.cpu_count() or 1
        self.niced, self.remember_failures, self.keep = niced, remember_failures, keep
        self.wt = os.path.join(self.cache, "wt")
        self.log = log or (lambda msg: None)

    def bin_dir(self, sha, flavour="native"):
        return os.path.join(self.cache, f"{sha[:12]}-{flavour}")

    def cached(self, sha, flavour="native"):
        """The status a build of sha would give without building, or None."""
        d = self.bin_dir(sha, flavour)
        if os.access(os.path.join(d, "pgvar_bench"), os.X_OK) and os.path.exists(os.path.join(d, "facts.json")):
            return "ok"
        for status in ("failed", "no_bench"):
            if os.path.exists(os.path.join(d, status.upper())):
                return status
        return None

    def _cmd(self, cmd):
        return nice(cmd) if self.niced else cmd

    def checkout(self, sha):
        """CACHE/wt at sha, clean: made on first use (a worktree of root), then reused."""
        if not os.path.exists(os.path.join(self.wt, ".git")):
            git("worktree", "prune", root=self.root, check=False)
            shutil.rmtree(self.wt, ignore_errors=True)
            git("worktree", "add", "--detach", "-f", self.wt, sha, root=self.root)
        else:
            subprocess.run(["git", "-C", self.wt, "checkout", "-q", "--detach", "-f", sha], check=True,
                           capture_output=True)
            subprocess.run(["git", "-C", self.wt, "clean", "-q", "-fdx"], check=True, capture_output=True)

    def build(self, sha, flavour="native"):
        """(status, binary or None, facts): status ok | failed | no_bench."""
        d = self.bin_dir(sha, flavour)
        binary = os.path.join(d, "pgvar_bench")
        status = self.cached(sha, flavour)
        if status == "ok":
            return "ok", binary, dict(json.load(open(os.path.join(d, "facts.json"))), cached=True)
        if status is not None:
            return status, None, {}
        os.makedirs(d, exist_ok=True)
        if not has_bench(sha, self.root):
            open(os.path.join(d, "NO_BENCH"), "w").close()
            return "no_bench", None, {}
        with open(os.path.join(self.cache, "lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # the worktree is one: one build at a time
            return self._build_locked(sha, flavour, d, binary)

    def _build_locked(self, sha, flavour, d, binary):
        self.checkout(sha)
        obj = os.path.join(self.wt, "build")
        shutil.rmtree(obj, ignore_errors=True)
        env = ccache_env(self.cache, self.root)
        env["GIT_DIR"] = os.path.join(self.cache, "no-such-git-dir")
        log = os.path.join(d, "build.log")
        start = datetime.datetime.now()
        ok = True
        with open(log, "w") as lf:
            for cmd in cmake_commands(self.wt, obj, flavour, self.jobs, ccache=bool(shutil.which("ccache"))):
                ok = ok and subprocess.run(self._cmd(cmd), stdout=lf, stderr=subprocess.STDOUT,
                                           env=env).returncode == 0
        secs = (datetime.datetime.now() - start).total_seconds()
        if not ok or not os.access(os.path.join(obj, "pgvar_bench"), os.X_OK):
            if self.remember_failures:
                open(os.path.join(d, "FAILED"), "w").close()
            return "failed", None, dict(build_seconds=secs, log=log)
        facts = dict(compiler="?", flags="", build_seconds=round(secs, 1))
        cache = {}
        for line in open(os.path.join(obj, "CMakeCache.txt")):
            m = re.match(r"^(CMAKE_CXX_COMPILER|CMAKE_CXX_FLAGS|CMAKE_CXX_FLAGS_RELEASE)(:[A-Z]+)?=(.*)$", line)
            if m:
                cache[m.group(1)] = m.group(3)
        facts["compiler"] = compiler_version(cache.get("CMAKE_CXX_COMPILER", "c++"))
        facts["flags"] = " ".join(x for x in (cache.get("CMAKE_CXX_FLAGS", ""), cache.get("CMAKE_CXX_FLAGS_RELEASE", ""),
                                              "-march=native" if flavour == "native" else "") if x)
        shutil.copy2(os.path.join(obj, "pgvar_bench"), binary + ".tmp")
        os.replace(binary + ".tmp", binary)
        with open(os.path.join(d, "facts.json"), "w") as f:
            json.dump(facts, f)
        self._prune()
        return "ok", binary, facts

    def _prune(self):
        """With keep = K, only the K most recent binaries stay."""
        if not self.keep:
            return
        dirs = [os.path.join(self.cache, e) for e in os.listdir(self.cache)
                if re.match(r"^[0-9a-f]{12}-(native|generic)$", e)]
        dirs.sort(key=os.path.getmtime, reverse=True)
        for old in dirs[self.keep:]:
            shutil.rmtree(old, ignore_errors=True)
