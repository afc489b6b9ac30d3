"""Reads a dataset directory's Parquet tables with pyarrow (no rotordaq code)
and checks them against the CSV tables beside them.

    python read_parquet.py DIR

For manifest.parquet / manifest.csv and features.parquet / features.csv:
same rows in the same order, every Parquet column name an identifier, each
column mapped back to its CSV name by the `rotordaq.sources` metadata,
numbers equal to the CSV's shortest round-trip text, nulls exactly where
the CSV cell is empty, and a unit for every column in `rotordaq.units`.
Exits non-zero with a message on the first mismatch.
"""

import csv
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def fail(msg):
    print(f"read_parquet: {msg}", file=sys.stderr)
    sys.exit(1)


def check(parquet_path, csv_path, want_units):
    table = pq.read_table(parquet_path)
    meta = table.schema.metadata or {}
    for key in (b"rotordaq.units", b"rotordaq.sources", b"rotordaq.version"):
        if key not in meta:
            fail(f"{parquet_path}: no {key.decode()} metadata")
    units = json.loads(meta[b"rotordaq.units"])
    sources = json.loads(meta[b"rotordaq.sources"])
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if table.num_rows != len(rows):
        fail(f"{parquet_path}: {table.num_rows} rows, {csv_path} {len(rows)}")
    cols = table.to_pydict()
    for name in table.column_names:
        if not IDENT.match(name):
            fail(f"{parquet_path}: column `{name}` is not an identifier")
        if name not in units or name not in sources:
            fail(f"{parquet_path}: column `{name}` has no unit or source")
        src = sources[name]
        if src not in rows[0]:
            fail(f"{parquet_path}: column `{name}` maps to `{src}`, not a CSV column")
        typ = table.schema.field(name).type
        for k, (value, row) in enumerate(zip(cols[name], rows)):
            cell = row[src]
            where = f"{parquet_path} row {k} column {name} ({src})"
            if value is None:
                if cell not in ("", "NaN"):
                    fail(f"{where}: null, CSV has `{cell}`")
                continue
            if isinstance(value, bool):
                if cell not in (str(value).lower(), str(int(value))):
                    fail(f"{where}: {value}, CSV has `{cell}`")
            elif isinstance(value, float):
                c = float(cell)
                if not (value == c or (math.isnan(value) and math.isnan(c))):
                    fail(f"{where}: {value!r}, CSV has `{cell}`")
            elif isinstance(value, int):
                if int(cell) != value:
                    fail(f"{where}: {value}, CSV has `{cell}`")
            elif str(value) != cell:
                fail(f"{where}: `{value}`, CSV has `{cell}` ({typ})")
    for name, unit in want_units.items():
        if units.get(name) != unit:
            fail(f"{parquet_path}: unit of {name} is {units.get(name)!r}, expected {unit!r}")
    print(f"{parquet_path}: {table.num_rows} rows x {table.num_columns} columns match {csv_path.name}")
    return table


def main():
    d = Path(sys.argv[1])
    m = check(d / "manifest.parquet", d / "manifest.csv",
              {"max_lift_m": "m", "duration_s": "s", "bytes": "B"})
    if m.schema.field("run_id").nullable:
        fail("manifest.parquet: run_id is nullable")
    f = check(d / "features.parquet", d / "features.csv",
              {"speed__inner_rpm": "rpm", "prox13x__1X1_amp": "m",
               "acc_ped_y__1X1_amp": "m/s^2", "prox13x__2X1_ratio": "1"})
    if "prox13x__1_over_2X1_ratio" not in f.column_names:
        fail("features.parquet: no prox13x__1_over_2X1_ratio")
    w = d / "windows.parquet"
    if w.exists():
        t = pq.read_table(w).to_pydict()
        runs = {}
        for run, k, path in zip(t["run_id"], t["window"], t["file"]):
            runs.setdefault((run, path), []).append(k)
        for (run, path), ks in runs.items():
            a = np.load(d / path)
            side = json.loads((d / path).with_suffix(".json").read_text())
            if a.dtype != np.float32 or a.shape != (len(ks), len(side["channels"]), side["samples"]):
                fail(f"{path}: {a.dtype} {a.shape}, index has {len(ks)} windows")
            if ks != list(range(len(ks))):
                fail(f"{path}: window indices {ks}")
        print(f"{w}: {len(t['run_id'])} windows of {len(runs)} runs match their .npy arrays")


if __name__ == "__main__":
    main()
