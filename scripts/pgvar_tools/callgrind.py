"""Instructions executed inside one benchmark's function, under valgrind's callgrind, on the fixed
workload (pgvar_bench --pgvar_fixed: fixed iteration counts). Counts do not depend on the
machine's load. The gate's --callgrind and the history's --callgrind count this one way.
"""
import os
import re
import subprocess
import tempfile

from .selection import exact_filter


class CallgrindError(Exception):
    pass


def benchmark_symbols(binary):
    """{BM_X: [demangled names]}: the functions BM_X(benchmark::State&) and BM_X(benchmark::State&,
    ...) (a benchmark registered with its case takes it) of binary, by nm. Their own symbols only,
    the ones whose name ends with BM_X's parameter list: a lambda's, or a std::function handler's,
    carries the enclosing function's name too, and callgrind toggles collection off again inside a
    second function matching --toggle-collect (the Group benchmarks' work is in such a lambda)."""
    try:
        out = subprocess.run(["nm", "-C", "--defined-only", binary], capture_output=True, text=True).stdout
    except OSError:
        return {}
    syms = {}
    for line in out.splitlines():
        parts = line.split(" ", 2)
        if len(parts) < 3 or parts[1] not in ("t", "T", "W"):
            continue
        name = parts[2]
        for m in re.finditer(r"(?:^|::)(BM_\w+)\(benchmark::State&", name):
            depth = 0
            for j in range(m.end(1), len(name)):  # the closing parenthesis of BM_X's parameters
                depth += {"(": 1, ")": -1}.get(name[j], 0)
                if depth == 0:
                    break
            if depth == 0 and j == len(name) - 1:
                syms.setdefault(m.group(1), []).append(name)
    return syms


def toggles(syms, name):
    """The --toggle-collect patterns of benchmark `name`: its function's exact symbols ('*' and '?'
    are callgrind's wildcards), or, for a binary without symbols, the plain shape by pattern."""
    fn = name.split("/")[0]
    return [s.replace("*", "?") for s in syms.get(fn, [])] or [f"*{fn}(benchmark::State&)"]


def count(binary, name, syms, out_prefix, wrap=lambda cmd: cmd):
    """The instruction count of benchmark `name`, or 0 when the toggle found nothing. Writes
    out_prefix.{callgrind,stdout,valgrind}; CallgrindError when valgrind fails."""
    out = out_prefix + ".callgrind"
    cmd = wrap(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                *[f"--toggle-collect={t}" for t in toggles(syms, name)], binary, "--pgvar_fixed",
                f"--benchmark_filter={exact_filter([name])}"])
    with open(out_prefix + ".stdout", "w") as so, open(out_prefix + ".valgrind", "w") as se:
        p = subprocess.run(cmd, stdout=so, stderr=se, env=dict(os.environ, OMP_WAIT_POLICY="passive"))
    if p.returncode != 0 or not os.path.exists(out):
        raise CallgrindError(f"valgrind failed on {name} (see {out_prefix}.valgrind)")
    m = re.search(r"^summary: (\d+)", open(out).read(), re.M)
    return int(m.group(1)) if m else 0


def counts(binary, names, wrap=lambda cmd: cmd):
    """{name: instructions} of the one-thread benchmarks among names that give a count; a
    benchmark valgrind fails on is left out."""
    result = {}
    syms = benchmark_symbols(binary)
    with tempfile.TemporaryDirectory(prefix="pgvar-callgrind.") as tmp:
        for i, name in enumerate(names):
            if "threads:2" in name:
                continue
            try:
                ir = count(binary, name, syms, os.path.join(tmp, str(i)), wrap)
            except CallgrindError:
                continue
            if ir > 0:
                result[name] = ir
    return result
