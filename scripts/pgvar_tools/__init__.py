"""pgvar's bench tooling, one package behind the commands in scripts/:

    worktree.py        a commit's pgvar_bench, built in a git worktree (the gate's base, the history)
    selection.py       which benchmarks the history and the gate's --short measure
    manifests.py       envs/*/bench.json: what each env adds to the tables, sets and cases below
    callgrind.py       instructions inside one benchmark function, under valgrind
    gate.py            scripts/bench-regress: HEAD against a base, timed or counted
    history.py         scripts/bench-history: records, change points, plots
    bisect.py          `bench-history find`: git bisect run over the gate's test
    table.py           scripts/bench-table
    sweep_vs_bench.py  scripts/sweep-vs-bench
    report_schema.py   a pgvar report checked against src/report/report_schema.json (jsonschema)

No module names an env: what is per env lives in the env's folder (manifests.py).
"""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PYTHON = "/usr/bin/python3"  # Debian's, with numpy, scipy and jsonschema
