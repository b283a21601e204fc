"""A digest of a run's rows, to check that a change leaves them as they were.

    python benchmarks/rows_digest.py runs/quick/results.jsonl [other/results.jsonl ...]

Prints, per file, the number of rows and a SHA-256 over them: rows sorted by key, each as sorted
JSON, with ``wall_time`` and ``measures`` (measurements, not results; files from before the
steering diagnostics have no measures) left out, and so is a key added to the rows later
(``OPTIONAL_KEYS``, e.g. ``guard``) where it holds its default: a run written before the key
existed digests like the same run written after. Rows are read as ``read_rows`` reads them.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json

from rss_gym.evaluation.results import OPTIONAL_KEYS, EpisodeRow, read_rows

# the later keys' defaults (None for ``guard``), which a row written before the key existed reads as
DEFAULTS = {f.name: f.default for f in dataclasses.fields(EpisodeRow) if f.name in OPTIONAL_KEYS}


def digest(path: str) -> tuple[int, str]:
    rows = sorted(read_rows(path), key=lambda r: r.key)
    h = hashlib.sha256()
    for row in rows:
        fields = {
            k: v
            for k, v in dataclasses.asdict(row).items()
            if k not in ("wall_time", "measures") and not (k in DEFAULTS and v == DEFAULTS[k])
        }
        h.update((json.dumps(fields, sort_keys=True) + "\n").encode())
    return len(rows), h.hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("paths", nargs="+")
    for path in parser.parse_args().paths:
        n, hexdigest = digest(path)
        print(f"{hexdigest}  {n} rows  {path}")


if __name__ == "__main__":
    main()
