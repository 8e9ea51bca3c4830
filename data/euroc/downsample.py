#!/usr/bin/env python3
"""Downsample the EuRoC MAV ground-truth trajectories from 200 Hz to 50 Hz for shipping.

Usage: python3 data/euroc/downsample.py [SOURCE_DIR] [OUTPUT_DIR]

SOURCE_DIR defaults to ../shared/data/euroc beside the repository (files `<SEQUENCE>.csv`, header
`t_s,x,y,z,qw,qx,qy,qz`, 200 Hz); OUTPUT_DIR defaults to the folder holding this script.

Every 4th row is kept (t = 0, 0.02, 0.04, ... s), and the last row is always kept so that the
duration is unchanged. Rows are copied byte for byte: no value is re-formatted, smoothed,
re-signed or re-estimated. The script prints the duration and the path length (sum of the
distances between consecutive samples) of the source and of the output, and fails if the
output path length is more than 1% shorter or longer than the source's.
Only the Python standard library is used.
"""
import math
import pathlib
import sys

SEQUENCES = ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium", "V2_03_difficult"]
HEADER = "t_s,x,y,z,qw,qx,qy,qz"
STRIDE = 4  # 200 Hz -> 50 Hz


def stats(rows):
    """Duration [s] and path length [m] of a list of CSV data rows."""
    t0 = float(rows[0].split(",")[0])
    t1 = float(rows[-1].split(",")[0])
    length = 0.0
    prev = None
    for row in rows:
        f = row.split(",")
        p = (float(f[1]), float(f[2]), float(f[3]))
        if prev is not None:
            length += math.dist(p, prev)
        prev = p
    return t1 - t0, length


def main():
    src = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2].parent / "shared/data/euroc")
    out = pathlib.Path(sys.argv[2]) if len(sys.argv) > 2 else pathlib.Path(__file__).resolve().parent
    for name in SEQUENCES:
        lines = (src / f"{name}.csv").read_text().splitlines()
        if lines[0].strip() != HEADER:
            sys.exit(f"{src / name}.csv: line 1: expected header {HEADER!r}, got {lines[0]!r}")
        rows = [line for line in lines[1:] if line.strip()]
        kept = rows[::STRIDE]
        if kept[-1] is not rows[-1]:
            kept.append(rows[-1])
        (out / f"{name}.csv").write_text(HEADER + "\n" + "\n".join(kept) + "\n")
        d0, l0 = stats(rows)
        d1, l1 = stats(kept)
        print(f"{name}: {len(rows)} -> {len(kept)} rows, duration {d0:.3f} -> {d1:.3f} s, "
              f"path {l0:.3f} -> {l1:.3f} m ({100 * (l1 - l0) / l0:+.3f} %)")
        if abs(l1 - l0) > 0.01 * l0:
            sys.exit(f"{name}: path length changed by more than 1%")


if __name__ == "__main__":
    main()
