"""bench_population's results cache: only the running code's fits are reused.

Two checkouts benchmarked side by side (an A/B) share the walkswap version
and, by default, the temp directory: a cache keyed by the version alone
made the second run report the first run's fits, and both runs' rows
together as twice the shots.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_population.py"


@pytest.fixture(scope="module")
def bench():
    if not BENCH.exists():
        pytest.skip("benchmarks/bench_population.py is not in this tree")
    spec = importlib.util.spec_from_file_location("bench_population_under_test", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(BENCH.parent))
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(BENCH.parent))
    return mod


def test_code_digest_is_of_the_source(bench, tmp_path, monkeypatch):
    digest = bench.code_digest()
    assert len(digest) == 12 and int(digest, 16) >= 0
    assert bench.code_digest() == digest
    # another source tree, same version: another digest
    pkg = tmp_path / "walkswap"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("__version__ = '0.1.0'\n")
    monkeypatch.setattr(bench.walkswap, "__file__", str(pkg / "__init__.py"))
    other = bench.code_digest()
    (pkg / "__init__.py").write_text("__version__ = '0.1.0'\n# changed\n")
    assert bench.code_digest() != other != digest


def test_cached_rows_of_other_code_and_duplicates_are_not_reused(bench, tmp_path, capsys):
    cache = tmp_path / "results.jsonl"
    rows = [
        {"index": 0, "matcher": "stepwise", "code": "aaa", "rmse": 1.0},
        {"index": 0, "matcher": "stepwise", "code": "bbb", "rmse": 2.0},   # other code
        {"index": 1, "matcher": "stepwise", "code": "aaa", "rmse": 3.0},
        {"index": 1, "matcher": "stepwise", "code": "aaa", "rmse": 4.0},   # appended again
        {"index": 1, "matcher": "global", "code": "aaa", "rmse": 5.0},     # not asked for
        {"index": 7, "matcher": "stepwise", "code": "aaa", "rmse": 6.0},   # beyond --shots
        {"index": 2, "matcher": "stepwise", "rmse": 7.0},                  # no digest: old file
    ]
    cache.write_text("".join(json.dumps(r) + "\n" for r in rows) + "\n")
    got = bench.load_cached_rows(cache, "aaa", 3, ["stepwise"])
    assert sorted((r["index"], r["rmse"]) for r in got) == [(0, 1.0), (1, 4.0)]
    assert "2 cached result(s) of other walkswap code left out" in capsys.readouterr().out
