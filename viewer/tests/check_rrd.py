#!/usr/bin/env python3
"""Checks an .rrd written by `sphaptic-view` with Rerun's own reader.

Reads the file with `rerun.chunk.RrdReader(path).stream()` (rerun-sdk 0.47),
walks its chunks (`Chunk.entity_path`, `.is_static`, `.num_rows`,
`.to_record_batch()`) and asserts:
- every `--entities` path exists (fnmatch patterns allowed, e.g. 'walls/*'),
- every `fluid` row holds `--fluid N` points (if given),
- `fluid` and every time series under `plots/` (or the `--series` given)
  have at least `--min-frames K` rows on the `sim_time` timeline,
- every row of the `--cells PATH=N` surfaces has N triangles or segments
  (`PATH=+`: at least one),
- with `--blueprint`, the file holds a blueprint (the default layout),
- the probe entities of `--probes P` exist (`probes/<i>`, `/proxy`,
  `/device`, `/force`, `plots/force/<i>`).
Exits 0 when all hold, 1 with one line per failure otherwise, 2 if the file
cannot be read.

    python check_rrd.py /tmp/x.rrd --fluid 2000 --min-frames 30 --probes 1 \
        --entities fluid walls/tank bodies/blob
"""

import argparse
import fnmatch
import json
import sys
from collections import defaultdict

DEFAULT_SERIES = [
    "plots/solver_rate_hz", "plots/real_time_factor", "plots/haptic_rate_hz",
    "plots/latency/mean_us", "plots/latency/max_us",
]


class Entity:
    def __init__(self):
        self.static_rows = 0
        self.rows = 0  # temporal rows with a sim_time
        self.components = set()
        self.point_counts = []  # per temporal row, for the positions component
        self.cell_counts = []  # per row (static too): triangles or segments
        self.times = []


def read(path):
    """{entity path: Entity} of the file's first recording, and its number of blueprints."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    entities = defaultdict(Entity)
    for chunk in reader.stream():
        ent = chunk.entity_path.lstrip("/")
        if ent.startswith("__"):
            continue
        e = entities[ent]
        batch = chunk.to_record_batch()
        names = batch.schema.names
        data = [n for n in names if n not in ("rerun.controls.RowId",) and ":" in n]
        e.components.update(data)
        for comp in ("Mesh3D:triangle_indices", "LineStrips3D:strips"):
            if comp in names:
                lengths = batch.column(comp).value_lengths()
                e.cell_counts += [v.as_py() for v in lengths if v.is_valid]
        if chunk.is_static:
            e.static_rows += chunk.num_rows
            continue
        if "sim_time" not in names:
            continue
        times = batch.column("sim_time")
        valid = [i for i in range(batch.num_rows) if times[i].is_valid]
        e.rows += len(valid)
        e.times += [times[i].value for i in valid]
        for comp in ("Points3D:positions",):
            if comp in names:
                lengths = batch.column(comp).value_lengths()
                e.point_counts += [lengths[i].as_py() for i in valid]
    return entities, len(reader.blueprints())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("path")
    ap.add_argument("--fluid", type=int, help="expected fluid points in every frame")
    ap.add_argument("--min-frames", type=int, default=1, help="K: least rows per time series")
    ap.add_argument("--probes", type=int, default=0, help="number of probes expected")
    ap.add_argument("--entities", nargs="*", default=[], help="paths (or fnmatch patterns) that must exist")
    ap.add_argument("--static", nargs="*", default=[], help="paths that must be logged static")
    ap.add_argument("--cells", nargs="*", default=[], metavar="PATH=N",
                    help="surfaces whose every row must have N triangles (or 2D segments); N '+': some")
    ap.add_argument("--series", nargs="*", default=None,
                    help="time series that must have K rows (default: the server rates and latencies)")
    ap.add_argument("--blueprint", action="store_true", help="require a blueprint in the file")
    ap.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    args = ap.parse_args()

    try:
        entities, blueprints = read(args.path)
    except Exception as e:  # noqa: BLE001 - any reader failure is a failed check
        print(f"check_rrd: cannot read {args.path}: {e}", file=sys.stderr)
        return 2

    failures = []
    if args.blueprint and not blueprints:
        failures.append("the file holds no blueprint")

    def exists(pattern):
        pattern = pattern.strip("/")
        return [p for p in entities if fnmatch.fnmatchcase(p, pattern)]

    required = list(args.entities)
    for i in range(args.probes):
        required += [f"probes/{i}", f"probes/{i}/proxy", f"probes/{i}/device",
                     f"probes/{i}/force", f"plots/force/{i}"]
    for pattern in required:
        if not exists(pattern):
            failures.append(f"entity '{pattern}' is missing")
    for pattern in args.static:
        hits = exists(pattern)
        if not any(entities[h].static_rows for h in hits):
            failures.append(f"entity '{pattern}' has no static data")

    for spec in args.cells:
        path, _, count = spec.rpartition("=")
        e = entities.get(path.strip("/"))
        if e is None or not e.cell_counts:
            failures.append(f"surface '{path}' is missing or has no cells")
        elif count == "+":
            if not all(e.cell_counts):
                failures.append(f"surface '{path}' has rows without cells")
        elif any(c != int(count) for c in e.cell_counts):
            failures.append(f"surface '{path}' has {sorted(set(e.cell_counts))} cells, expected {count}")

    fluid = entities.get("fluid")
    if fluid is None:
        if args.fluid is not None:
            failures.append("entity 'fluid' is missing")
    else:
        if fluid.rows < args.min_frames:
            failures.append(f"'fluid' has {fluid.rows} frames, expected at least {args.min_frames}")
        if args.fluid is not None:
            bad = [c for c in fluid.point_counts if c != args.fluid]
            if bad or not fluid.point_counts:
                failures.append(
                    f"'fluid' frames with a point count other than {args.fluid}: {len(bad)} of "
                    f"{len(fluid.point_counts)} (e.g. {bad[:5]})"
                )

    series = DEFAULT_SERIES if args.series is None else args.series
    series = series + [f"plots/force/{i}" for i in range(args.probes)]
    for path in series:
        e = entities.get(path.strip("/"))
        if e is None:
            failures.append(f"time series '{path}' is missing")
        elif e.rows < args.min_frames:
            failures.append(f"time series '{path}' has {e.rows} rows, expected at least {args.min_frames}")

    summary = {
        "path": args.path,
        "entities": {
            p: {"rows": e.rows, "static_rows": e.static_rows,
                "points": (min(e.point_counts), max(e.point_counts)) if e.point_counts else None}
            for p, e in sorted(entities.items())
        },
        "failures": failures,
    }
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        for p, e in sorted(entities.items()):
            pts = f", points {min(e.point_counts)}..{max(e.point_counts)}" if e.point_counts else ""
            print(f"  {p}: {e.rows} rows{', static' if e.static_rows else ''}{pts}")
    for f in failures:
        print(f"check_rrd: FAIL {args.path}: {f}", file=sys.stderr)
    if not failures:
        print(f"check_rrd: OK {args.path} ({len(entities)} entities)", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
