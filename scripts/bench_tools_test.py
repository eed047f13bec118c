#!/usr/bin/python3
"""Unit tests of the bench tooling's package, scripts/pgvar_tools/: the env manifests (reading,
and a clear error naming the file and the key), the benchmark selection, the gate's decision
statistics, the worktree builder's command lines, the table's rows from a manifest, and the
report schema check (jsonschema). No build of pgvar, no valgrind.
Run: /usr/bin/python3 scripts/bench_tools_test.py  (ctest: bench_tools_unit).
"""
import copy
import io
import json
import os
import shutil
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from pgvar_tools import ROOT, gate, manifests, selection, table, worktree  # noqa: E402
from pgvar_tools import report_schema  # noqa: E402


def real_manifest():
    """One env's manifest as committed (the first by rank), as JSON data."""
    m = manifests.load()[0]
    return m.env, json.loads(json.dumps(m))


class Manifests(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="bench-tools-test.")
        self.env, self.data = real_manifest()

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def write(self, env, data):
        d = os.path.join(self.tmp, "envs", env)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, "bench.json"), "w") as f:
            f.write(data if isinstance(data, str) else json.dumps(data))

    def error(self, data, env="e1", clear=True):
        if clear:
            shutil.rmtree(os.path.join(self.tmp, "envs"), ignore_errors=True)
        self.write(env, data)
        with self.assertRaises(manifests.ManifestError) as cm:
            manifests.load(self.tmp)
        return str(cm.exception)

    def test_the_committed_manifests_load(self):
        ms = manifests.load()
        self.assertGreaterEqual(len(ms), 1)
        self.assertEqual([m["rank"] for m in ms], sorted(m["rank"] for m in ms))
        for m in ms:
            self.assertTrue(m.path.startswith("envs" + os.sep) and m.path.endswith("bench.json"))
        self.assertTrue(manifests.sweep_cases(ms))

    def test_every_env_folder_with_benchmarks_has_a_manifest(self):
        # Each <env>_bench.cpp (in bench/ or in the env's folder) is an env's; its folder holds
        # the manifest.
        import glob
        files = glob.glob(os.path.join(ROOT, "bench", "*_bench.cpp")) + glob.glob(os.path.join(ROOT, "envs", "*", "*_bench.cpp"))
        benches = [os.path.basename(f)[:-len("_bench.cpp")] for f in files]
        envs = {m.env for m in manifests.load()}
        for b in benches:
            if os.path.isdir(os.path.join(ROOT, "envs", b)):
                self.assertIn(b, envs, f"envs/{b}/bench.json")

    def test_order_is_rank_then_folder(self):
        a, b = copy.deepcopy(self.data), copy.deepcopy(self.data)
        b["rank"] = a["rank"] - 1
        for case in b["sweep_cases"]:
            case["name"] += "_b"
        self.write("aaa", a)
        self.write("zzz", b)
        self.assertEqual([m.env for m in manifests.load(self.tmp)], ["zzz", "aaa"])

    def test_not_json(self):
        msg = self.error("{ not json")
        self.assertIn(os.path.join("envs", "e1", "bench.json") + ": not JSON", msg)

    def test_missing_key_names_file_and_key(self):
        d = copy.deepcopy(self.data)
        del d["callgrind"]["short"]
        self.assertEqual(self.error(d), os.path.join("envs", "e1", "bench.json") + ": callgrind.short: missing")

    def test_unknown_key(self):
        d = copy.deepcopy(self.data)
        d["table"][0]["colour"] = "red"
        self.assertEqual(self.error(d), os.path.join("envs", "e1", "bench.json") + ": table[0].colour: unknown key")

    def test_wrong_type_names_the_key(self):
        d = copy.deepcopy(self.data)
        d["rank"] = "first"
        msg = self.error(d)
        self.assertTrue(msg.startswith(os.path.join("envs", "e1", "bench.json") + ": rank: "), msg)

    def test_bad_quantity_and_pass(self):
        d = copy.deepcopy(self.data)
        d["table"][0]["value"] = "speed BM_X"
        self.assertIn(": table[0].value: ", self.error(d))
        d = copy.deepcopy(self.data)
        d["table"][0]["pass"] = "ratio < 2"
        self.assertIn(": table[0].pass: ", self.error(d, "e2"))

    def test_bad_placeholder(self):
        d = copy.deepcopy(self.data)
        d["table"][0]["measured"] = "{ms value}"
        msg = self.error(d)
        self.assertIn("table[0].measured: {ms value}: expected {FMT WHAT}", msg)

    def test_bad_regex(self):
        d = copy.deepcopy(self.data)
        d["callgrind"]["full"] = ["BM_X("]
        self.assertIn("callgrind.full[0]: not a regex", self.error(d))

    def test_duplicate_case_names(self):
        self.write("e0", self.data)
        msg = self.error(self.data, "e1", clear=False)
        self.assertIn("sweep_cases[0].name", msg)
        self.assertIn("already a case of", msg)

    def test_callgrind_filter_and_layers(self):
        d = copy.deepcopy(self.data)
        d["callgrind"] = {"full": ["BM_A/", "BM_B"], "short": ["BM_A/"]}
        d["history"]["layers"] = {"BM_Ref": "reference"}
        self.write("e1", d)
        ms = manifests.load(self.tmp)
        self.assertEqual(manifests.callgrind_filter(ms, False), "^(BM_A/|BM_B)")
        self.assertEqual(manifests.callgrind_filter(ms, True), "^(BM_A/)")
        self.assertEqual(manifests.history_layers(ms), {"reference": ["BM_Ref"]})
        self.assertEqual(manifests.callgrind_filter([], True), "^$")


class Selection(unittest.TestCase):
    def test_exclusions(self):
        rules = selection.EXCLUSIONS + [(r"/policy:1", "an env's own")]
        names = ["BM_XGroup/rtg:1/baseline:1/batch:64/threads:1/real_time",
                 "BM_XGroup/rtg:1/baseline:1/batch:64/threads:2/real_time",
                 "BM_XGroup/rtg:0/baseline:1/batch:64/threads:1/real_time",
                 "BM_XGroup/rtg:1/baseline:1/batch:1024/threads:1/real_time",
                 "BM_XRandomFloor", "BM_XRollout/batch:64", "BM_XPolicy/policy:1"]
        self.assertEqual(selection.selected(names, rules),
                         ["BM_XGroup/rtg:1/baseline:1/batch:64/threads:1/real_time", "BM_XRollout/batch:64"])
        self.assertEqual(selection.excluded("BM_XPolicy/policy:1", rules), "an env's own")

    def test_exact_filter(self):
        import re
        f = selection.exact_filter(["BM_A/x:1/real_time", "BM_B(c)"])
        self.assertEqual(f, r"^(BM_A/x:1|BM_B\(c\))(/iterations:[0-9]+)?(/real_time)?$")
        self.assertTrue(re.search(f, "BM_A/x:1/iterations:4/real_time"))
        self.assertFalse(re.search(f, "BM_A/x:10"))
        self.assertNotIn("\\-", selection.exact_filter(["BM_a-b"]))


class GateDecision(unittest.TestCase):
    def test_verdict(self):
        v = lambda p, ch: gate.verdict(p, ch, 0.01, 10.0)
        self.assertEqual(v(0.001, 12.0), "REGRESSION")
        self.assertEqual(v(0.001, 9.9), "differs, within threshold")
        self.assertEqual(v(0.001, -12.0), "faster")
        self.assertEqual(v(0.02, 50.0), "ok")
        self.assertEqual(v(None, 50.0), "no U test")

    @staticmethod
    def runs(name, base, head, field="cpu_time"):
        mk = lambda xs: [{"name": name, field: x, "real_time": x, "iterations": 10, "time_unit": "ns"} for x in xs]
        return {"base": mk(base), "head": mk(head)}

    def test_decide_medians_and_fields(self):
        runs = {"BM_Cpu": self.runs("BM_Cpu", [100, 101, 99, 100], [120, 120, 119, 500]),
                "BM_Wall/real_time": self.runs("BM_Wall/real_time", [100] * 4, [105] * 4, "real_time"),
                "BM_Quiet": self.runs("BM_Quiet", [100] * 4, [150] * 4)}
        diff = [{"name": "BM_Cpu", "time_unit": "ns", "utest": {"cpu_pvalue": 0.001, "time_pvalue": 0.5}},
                {"name": "BM_Wall/real_time", "time_unit": "ns", "utest": {"cpu_pvalue": 0.5, "time_pvalue": 0.001}},
                {"name": "BM_Quiet", "time_unit": "ns", "utest": {"cpu_pvalue": 0.2}},
                {"name": "OVERALL_GEOMEAN", "time_unit": "ns"}]
        rows, bad = gate.decide(diff, runs, 0.01, 10.0)
        self.assertEqual(bad, ["BM_Cpu"])
        by = {r["name"]: r for r in rows}
        self.assertAlmostEqual(by["BM_Cpu"]["change_pct"], 20.0)  # medians: 100 -> 120, the outlier ignored
        self.assertEqual(by["BM_Cpu"]["time"], "cpu")
        self.assertEqual(by["BM_Wall/real_time"]["time"], "wall")
        self.assertEqual(by["BM_Wall/real_time"]["verdict"], "differs, within threshold")
        self.assertEqual(by["BM_Quiet"]["verdict"], "ok")  # +50% but p >= alpha: not flagged
        self.assertNotIn("OVERALL_GEOMEAN", by)

    def test_confirm_sample_takes_the_quickest(self):
        runs = {n: self.runs(n, [t] * 3, [t] * 3) for n, t in (("BM_Slow", 1000), ("BM_Fast", 1), ("BM_Mid", 50))}
        self.assertEqual(gate.confirm_sample(["BM_Slow", "BM_Fast", "BM_Mid"], runs, 2), ["BM_Fast", "BM_Mid"])

    def test_callgrind_decide(self):
        rows, bad = gate.callgrind_decide({"BM_A": (1000, 1030), "BM_B": (1000, 1010), "BM_C": (1000, 900),
                                           "BM_D": (0, 5)}, 2.0)
        self.assertEqual(bad, 1)
        self.assertEqual([r[4] for r in rows], ["REGRESSION", "ok", "fewer", "no count (toggle missed the function?)"])

    def test_options(self):
        o = gate.Options(["--short"])
        self.assertEqual((o.threshold, o.rounds, o.reps, o.alpha, o.confirm_max), (10.0, 10, 1, 0.01, 8))
        self.assertEqual(gate.Options(["--callgrind"]).threshold, 2.0)
        self.assertEqual(gate.Options(["HEAD~3", "--threshold=5"]).base_ref, "HEAD~3")
        for bad in (["--rounds", "2"], ["--threshold", "x"], ["--confirm-max", "0"], ["--bogus"], ["A", "B"]):
            with self.assertRaises(gate.GateError, msg=bad):
                gate.Options(bad)

    def test_compare_timing_confirms(self):
        # Two passes on canned numbers: the first flags two, the confirmation one of them.
        passes = iter([(["BM_A", "BM_B"]), (["BM_A"])])
        calls = []

        def fake_pass(A, B, filt, d, opts, rounds, log):
            calls.append((filt, rounds))
            bad = next(passes)
            return [], bad, {n: self.runs(n, [1], [1]) for n in bad}
        real, gate.timing_pass = gate.timing_pass, fake_pass
        try:
            with tempfile.TemporaryDirectory() as d:
                buf = io.StringIO()
                r = gate.compare_timing("a", "b", "^x$", gate.Options([]), d, gate.Log(buf))
                with open(os.path.join(d, "confirmed.list")) as f:
                    self.assertEqual(f.read(), "BM_A\n")
        finally:
            gate.timing_pass = real
        self.assertEqual((r["code"], r["flagged"], r["confirmed"]), (1, ["BM_A", "BM_B"], ["BM_A"]))
        self.assertEqual(calls[1], (selection.exact_filter(["BM_A", "BM_B"]), 20))
        self.assertIn("bench-regress: FAIL: 1 benchmark(s) slower by more than 10% with p < 0.01 "
                      "(Mann-Whitney U), in both passes:", buf.getvalue())


class Worktree(unittest.TestCase):
    def test_cmake_commands(self):
        conf, build = worktree.cmake_commands("/s", "/s/build", "native", 3)
        self.assertEqual(conf, ["cmake", "-S", "/s", "-B", "/s/build", "-DCMAKE_BUILD_TYPE=Release",
                                "-DPGVAR_BUILD_TESTS=OFF", "-DPGVAR_NATIVE=ON", "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"])
        self.assertEqual(build, ["cmake", "--build", "/s/build", "-j", "3", "--target", "pgvar_bench"])
        conf, _ = worktree.cmake_commands("/s", "/b", "generic", 1, ccache=False)
        self.assertIn("-DPGVAR_NATIVE=OFF", conf)
        self.assertNotIn("-DCMAKE_CXX_COMPILER_LAUNCHER=ccache", conf)
        with self.assertRaises(ValueError):
            worktree.cmake_commands("/s", "/b", "debug", 1)

    def test_layout_and_ccache(self):
        b = worktree.Builder(os.path.join(ROOT, "build-x"), jobs=2)
        self.assertEqual(b.bin_dir("0123456789abcdef", "generic"), os.path.join(ROOT, "build-x", "0123456789ab-generic"))
        self.assertEqual(b.wt, os.path.join(ROOT, "build-x", "wt"))
        self.assertEqual(worktree.ccache_env(os.path.join(ROOT, "build-x"), env={})["CCACHE_BASEDIR"], ROOT)
        self.assertEqual(worktree.ccache_env("/elsewhere/c", env={})["CCACHE_BASEDIR"], "/elsewhere/c")
        self.assertEqual(worktree.nice(["x"]), ["nice", "-n", "19", "x"])

    def test_cached_markers(self):
        with tempfile.TemporaryDirectory() as d:
            b = worktree.Builder(d)
            sha = "f" * 40
            self.assertIsNone(b.cached(sha))
            os.makedirs(b.bin_dir(sha))
            open(os.path.join(b.bin_dir(sha), "NO_BENCH"), "w").close()
            self.assertEqual(b.cached(sha), "no_bench")
            self.assertEqual(b.build(sha), ("no_bench", None, {}))


class Table(unittest.TestCase):
    def test_row_from_a_manifest(self):
        runs = {"BM_Core": [{"items_per_second": 1e8}] * 3, "BM_Floor": [{"seconds_per_step": 4e-9}],
                "BM_Extra": [{"seconds_per_step": 1e-9}]}
        spec = {"label": "core", "value": "seconds_per_step BM_Core", "against": "seconds_per_step BM_Floor",
                "measured": "{ns value}", "reference": "floor {ns against}, extra {ns seconds_per_step BM_Extra}, "
                "constant {rate 2e6}", "ratio": "{x ratio} the floor", "target": "<= 2x", "pass": "ratio <= 2"}
        f = table.Figures(runs)
        self.assertEqual(table.manifest_row(f, spec), ("core", "10 ns", "floor 4 ns, extra 1 ns, constant 2 M/s",
                                                       "2.50x the floor", "<= 2x", "**missed**"))
        spec = dict(spec, value="seconds_per_step BM_Missing", against=5e-9)
        self.assertEqual(table.manifest_row(table.Figures(runs), spec)[3:], ("n/a the floor", "<= 2x", "n/a"))


class ReportSchema(unittest.TestCase):
    def test_a_bad_report_names_the_path(self):
        with self.assertRaises(report_schema.SchemaError) as cm:
            report_schema.validate({"schema": "pgvar-report/2"})
        self.assertIn("missing", str(cm.exception))
        with self.assertRaises(report_schema.SchemaError) as cm:
            report_schema.validate({"schema": "pgvar-report/1"})
        self.assertIn("pgvar-report/1", str(cm.exception))

    def test_the_committed_report_passes(self):
        path = os.path.join(ROOT, "results", "sweep-default.json")
        if not os.path.exists(path):
            self.skipTest("no results/sweep-default.json")
        with open(path) as f:
            report_schema.validate(json.load(f))

    def test_load_report_exits_2(self):
        with tempfile.NamedTemporaryFile("w", suffix=".json") as f:
            f.write('{"schema": "pgvar-report/2", "x": NaN}')
            f.flush()
            err = io.StringIO()
            real, sys.stderr = sys.stderr, err
            try:
                with self.assertRaises(SystemExit) as cm:
                    report_schema.load_report(f.name, prog="t")
            finally:
                sys.stderr = real
        self.assertEqual(cm.exception.code, 2)
        self.assertIn("not JSON", err.getvalue())


if __name__ == "__main__":
    unittest.main(verbosity=1)
