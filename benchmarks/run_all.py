"""Run every benchmark and assemble BENCHMARKS.md at the repository root.

Run from the repository root (``make bench`` does this)::

    .venv/bin/python benchmarks/run_all.py            # full runs, writes BENCHMARKS.md
    .venv/bin/python benchmarks/run_all.py --reuse    # keep existing *_results.md files
    .venv/bin/python benchmarks/run_all.py --quick    # smoke run of every benchmark

Every ``benchmarks/bench_*.py`` script runs in its own subprocess (one
after another, so that they do not compete for the cores).  A script
``bench_NAME.py`` that writes ``benchmarks/NAME_results.md`` contributes
that file; one that writes no markdown contributes its standard output as a
fenced block.  ``--quick`` is passed to the scripts that accept it (the
others run as they are); a quick run writes no BENCHMARKS.md unless
``--output`` is given, since its numbers are only a smoke test.
"""

from __future__ import annotations

import argparse
import datetime
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: Preferred order in BENCHMARKS.md; other bench_*.py scripts follow by name.
ORDER = ("bench_plate.py", "bench_raster.py", "bench_track.py", "bench_track_cli.py",
         "bench_models.py", "bench_render.py", "bench_exr.py", "bench_run.py", "bench_memory.py")

HEADER = """# walkswap benchmarks

Assembled by `benchmarks/run_all.py` from the benchmark scripts in `benchmarks/`
(see `benchmarks/README.md` for what each one measures). To regenerate:

    make bench
    # or
    .venv/bin/python benchmarks/run_all.py           # everything
    .venv/bin/python benchmarks/run_all.py --reuse   # rerun only benchmarks without results

The numbers below come from a shared 2-core virtual machine on which other jobs
run at the same time, so absolute rates vary from run to run and are
pessimistic; the ratios between methods measured in the same run (global vs
stepwise, histogram-mode vs MOG2) are what the figures are for.
"""


def scripts() -> list[Path]:
    found = {p.name: p for p in HERE.glob("bench_*.py")}
    first = [found.pop(n) for n in ORDER if n in found]
    return first + [found[n] for n in sorted(found)]


def results_file(script: Path) -> Path:
    return script.with_name(script.stem.removeprefix("bench_") + "_results.md")


def accepts_quick(script: Path) -> bool:
    return re.search(r"""add_argument\(\s*["']--quick["']""", script.read_text()) is not None


def run(script: Path, quick: bool) -> dict:
    cmd = [sys.executable, str(script.relative_to(ROOT))]
    if quick and accepts_quick(script):
        cmd.append("--quick")
    shown = " ".join([".venv/bin/python", *cmd[1:]])
    print(f"\n=== {shown}", flush=True)
    t0 = time.time()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, bufsize=1)
    lines = []
    for line in proc.stdout:            # echo as it comes: the long ones take minutes
        sys.stdout.write(line)
        sys.stdout.flush()
        lines.append(line)
    rc = proc.wait()
    seconds = time.time() - t0
    out = results_file(script)
    wrote = out.exists() and out.stat().st_mtime >= t0 - 1
    print(f"=== {script.name}: exit {rc}, {seconds:.0f} s"
          + (f", wrote {out.relative_to(ROOT)}" if wrote else ""), flush=True)
    return {"script": script, "command": shown, "rc": rc, "seconds": seconds,
            "stdout": "".join(lines), "wrote": wrote}


def _written(path: Path) -> str:
    """When a results file was written: its last commit's date where the file is
    as committed (a checkout sets every file's mtime), else its mtime."""
    try:
        dirty = subprocess.run(["git", "status", "--porcelain", "--", str(path)], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
        if not dirty:
            date = subprocess.run(["git", "log", "-1", "--format=%cd",
                                   "--date=format:%Y-%m-%d %H:%M", "--", str(path)],
                                  cwd=ROOT, capture_output=True, text=True,
                                  check=True).stdout.strip()
            if date:
                return date
    except (OSError, subprocess.CalledProcessError):
        pass
    return datetime.datetime.fromtimestamp(path.stat().st_mtime).strftime("%Y-%m-%d %H:%M")


def section(entry: dict) -> str:
    script = entry["script"]
    out = results_file(script)
    if entry.get("reused"):
        stamp = _written(out)
        body = out.read_text().rstrip()
        return f"{body}\n\n*(reused from an earlier run, {out.name} of {stamp})*\n"
    if entry["rc"] != 0:
        tail = "\n".join(entry["stdout"].rstrip().splitlines()[-30:])
        return (f"## {script.name}\n\nFAILED (exit {entry['rc']}) running "
                f"`{entry['command']}`; last lines of its output:\n\n```\n{tail}\n```\n")
    if entry["wrote"]:
        return out.read_text().rstrip() + "\n"
    doc = (script.read_text().split('"""')[1].strip().splitlines() or [script.name])[0]
    doc = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", doc)     # reST roles mean nothing in markdown
    return (f"## {doc.rstrip('.')} (benchmarks/{script.name})\n\n"
            f"Command: `{entry['command']}` (this script writes no markdown; its output "
            f"as printed, {entry['seconds']:.0f} s):\n\n```\n{entry['stdout'].rstrip()}\n```\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="pass --quick to every benchmark that takes it; smoke test, "
                             "writes no BENCHMARKS.md unless --output is given")
    parser.add_argument("--reuse", action="store_true",
                        help="keep existing benchmarks/*_results.md files and rerun only the "
                             "benchmarks that have none")
    parser.add_argument("--output", type=Path, default=None,
                        help="assembled file (default BENCHMARKS.md at the repository root)")
    args = parser.parse_args(argv)
    if args.quick and args.reuse:
        parser.error("--quick and --reuse do not go together (quick runs write no results)")
    entries = []
    for script in scripts():
        if args.reuse and results_file(script).exists():
            print(f"\n=== {script.name}: reusing {results_file(script).relative_to(ROOT)}")
            entries.append({"script": script, "reused": True, "rc": 0})
            continue
        entries.append(run(script, args.quick))
    failed = [e["script"].name for e in entries if e["rc"] != 0]
    output = args.output if args.output is not None else (None if args.quick
                                                           else ROOT / "BENCHMARKS.md")
    if output is not None:
        from _machine import write_results  # benchmarks/ is on sys.path when run

        print()
        write_results(output, HEADER + "\n" + "\n".join(section(e) for e in entries))
    if failed:
        print(f"failed: {', '.join(failed)}")
        return 1
    print("all benchmarks ran")
    return 0


if __name__ == "__main__":
    sys.exit(main())
