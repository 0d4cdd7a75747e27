"""Write docs/reference.md from the schema (cranebrake/schema.py) and the family table.

Usage: .venv/bin/python docs/scripts/reference.py [--check]   (--check: exit 1 if the file is out of date)
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from cranebrake.reference import render  # noqa: E402

TARGET = ROOT / "docs" / "reference.md"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/reference.md is out of date")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = TARGET.read_text() if TARGET.exists() else ""
        print("docs/reference.md is " + ("up to date" if current == text else "OUT OF DATE"))
        return 0 if current == text else 1
    TARGET.write_text(text)
    print(f"wrote {TARGET.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
