"""The configs the docs show run as pasted: every ```json block of README.md (a whole config), and
every ```json block of the *_NOTES.md under envs/ and src/ that is a whole config (it has "envs")
or an env object (it has "name": run in a small sweep around it), is written to a file as it
stands, comments included, and given to `pgvar sweep` (or `pgvar train`, when it has a "train"
object), which must exit 0.

    python3 scripts/readme_examples_test.py PGVAR_BINARY
"""
import glob
import json
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
BLOCK = re.compile(r"^```json[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def blocks(path):
    with open(path, encoding="utf-8") as f:
        return [m.group(1) for m in BLOCK.finditer(f.read())]


def strip_comments(text):
    """Only to look at a block's keys; pgvar itself reads the comments (nlohmann-json skips them)."""
    out, i, in_string = [], 0, False
    while i < len(text):
        c = text[i]
        if in_string:
            out.append(c)
            if c == "\\":
                out.append(text[i + 1])
                i += 1
            elif c == '"':
                in_string = False
        elif c == '"':
            in_string = True
            out.append(c)
        elif text.startswith("//", i):
            while i < len(text) and text[i] != "\n":
                i += 1
            continue
        elif text.startswith("/*", i):
            i = text.index("*/", i) + 2
            continue
        else:
            out.append(c)
        i += 1
    return "".join(out)


def main():
    pgvar = sys.argv[1]
    examples = [("README.md", b, True) for b in blocks(os.path.join(ROOT, "README.md"))]
    for notes in sorted(glob.glob(os.path.join(ROOT, "envs", "**", "*_NOTES.md"), recursive=True) +
                        glob.glob(os.path.join(ROOT, "src", "**", "*_NOTES.md"), recursive=True)):
        examples += [(os.path.relpath(notes, ROOT), b, False) for b in blocks(notes)]
    failed = ran = 0
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PGVAR_REFERENCE_DIR=os.path.join(tmp, "reference"))
        for k, (where, text, must_be_config) in enumerate(examples):
            try:
                keys = json.loads(strip_comments(text))
            except ValueError as e:
                print("FAIL %s, json block %d: not JSON even without its comments (%s)" % (where, k, e))
                failed += 1
                continue
            if isinstance(keys, dict) and "name" in keys and "envs" not in keys:
                # An env object, as the notes show them: it runs in the smallest sweep around it,
                # its own text (comments and all) pasted in.
                text = '{"replicates": 20, "batch_sizes": [2], "envs": [\n' + text + '\n]}\n'
                keys = {"envs": [keys]}
            if not isinstance(keys, dict) or "envs" not in keys:
                if must_be_config:
                    print("FAIL %s, json block %d: not a whole config (no \"envs\"); README examples "
                          "are pasted whole" % (where, k))
                    failed += 1
                continue
            path = os.path.join(tmp, "example-%d.json" % k)
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
            command = "train" if "train" in keys else "sweep"
            args = [pgvar, command, path, "--out", os.path.join(tmp, "out-%d.json" % k), "--threads", "2"]
            if command == "sweep":
                args.append("--quiet")
            r = subprocess.run(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            ran += 1
            if r.returncode != 0:
                print("FAIL %s, json block %d: pgvar %s exited %d: %s"
                      % (where, k, command, r.returncode, r.stderr.strip().splitlines()[-1:]))
                failed += 1
            else:
                print("ok   %s, json block %d (pgvar %s)" % (where, k, command))
    if ran == 0:
        print("FAIL: no config found in the docs")
        failed += 1
    print("readme examples: %d configs run, %d problems" % (ran, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
