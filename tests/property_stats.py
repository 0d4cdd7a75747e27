"""Sum the shards of the long property run (build/property-stats/<test>.shard<k>of<n>.json) into <test>.json.

Counts add up; the worst residual (and its example) is the worst over the shards; elapsed_s is the
longest shard's (they run at once). Prints one line per test. `make test-long` runs it after the shards.
"""
from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

STATS_DIR = Path(os.environ.get("CRANEBRAKE_PROPERTY_STATS",
                                Path(__file__).resolve().parents[1] / "build" / "property-stats"))
SHARD_FILE = re.compile(r"^(?P<test>.+)\.shard(?P<k>\d+)of(?P<n>\d+)\.json$")


def merge(stats_dir: Path = STATS_DIR) -> dict[str, dict]:
    groups: dict[str, list[dict]] = {}
    for path in sorted(stats_dir.glob("*.shard*of*.json")):
        match = SHARD_FILE.match(path.name)
        if match:
            groups.setdefault(match["test"], []).append(json.loads(path.read_text()))
    merged = {}
    for test, shards in groups.items():
        worst = max(shards, key=lambda d: d["worst_residual"])
        total = dict(test=test, shards=len(shards),
                     **{k: sum(d[k] for d in shards) for k in ("plans", "feasible", "infeasible")},
                     worst_residual=worst["worst_residual"], worst_case=worst["worst_case"],
                     known_bug_hits=[hit for d in shards for hit in d["known_bug_hits"]],
                     started=min(d["started"] for d in shards), elapsed_s=max(d["elapsed_s"] for d in shards))
        (stats_dir / f"{test}.json").write_text(json.dumps(total, indent=1))
        merged[test] = total
    return merged


def main() -> int:
    merged = merge()
    for d in merged.values():
        print(f"{d['test']}: {d['plans']} plans ({d['feasible']} feasible, {d['infeasible']} infeasible) in "
              f"{d['shards']} shards, worst residual {d['worst_residual']:.3e} rad, known-bug hits "
              f"{len(d['known_bug_hits'])}, {d['elapsed_s']} s")
    if not merged:
        print(f"no shard records in {STATS_DIR}", file=sys.stderr)
    return 0 if merged else 1


if __name__ == "__main__":
    sys.exit(main())
