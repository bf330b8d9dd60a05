#!/usr/bin/python3
"""Writes one large LAS 1.4 file (point format 6) of real scans replicated side by side.

For the large-cloud measurements of docs/scale.md: the points of the given text scans (Oakland
3-D's `x y z label confidence` files, or any text file whose first four columns are x y z label)
are joined into one scan, which is copied on a square grid of copies, each shifted by whole
metres (its extent plus --gap), until the file holds --points points. Labels go to the
classification byte through --class-map (a dvs class-map CSV `fine_id,class_index,...`: the class
index, 0-254; ignored ids get 255), or as given when no map is named. Coordinates are kept to the
millimetre (scale 0.001), in the scans' own frame plus the copies' shifts.

Usage: scripts/make_big_las.py --out big.las --points 100000000 \\
           ../shared/data/oakland3d/oakland_part2_a[cdeg]*.xyz_label_conf \\
           [--class-map ../shared/data/oakland3d/classmap-5.csv] [--gap 10]

Needs NumPy (Debian: python3-numpy; /usr/bin/python3 is Debian's Python). Writes through a
temporary file beside --out, renamed when complete.
"""
import argparse
import math
import os
import struct
import sys

import numpy as np

RECORD = np.dtype([("X", "<i4"), ("Y", "<i4"), ("Z", "<i4"), ("intensity", "<u2"), ("returns", "u1"),
                   ("flags", "u1"), ("classification", "u1"), ("user", "u1"), ("angle", "<i2"),
                   ("source", "<u2"), ("gps", "<f8")])
assert RECORD.itemsize == 30  # LAS point format 6


def read_scan(paths, class_map):
    parts = []
    for path in paths:
        data = np.loadtxt(path, comments="#", usecols=(0, 1, 2, 3), ndmin=2)
        if data.shape[0] == 0:
            sys.exit(f"make_big_las.py: {path}: no point")
        parts.append(data)
    scan = np.concatenate(parts)
    labels = scan[:, 3].astype(np.int64)
    if class_map:
        table = {}
        with open(class_map) as f:
            next(f)
            for line in f:
                fields = line.strip().split(",")
                if len(fields) >= 2 and fields[0]:
                    table[int(fields[0])] = int(fields[1])
        unknown = set(np.unique(labels).tolist()) - set(table)
        if unknown:
            sys.exit(f"make_big_las.py: {class_map}: no class for label(s) {sorted(unknown)[:10]}")
        lookup = np.vectorize(lambda v: table[v] if table[v] >= 0 else 255)
        labels = lookup(labels)
    if labels.min() < 0 or labels.max() > 255:
        sys.exit("make_big_las.py: labels outside 0..255; give --class-map")
    return scan[:, :3], labels.astype(np.uint8)


def header(count, scale, offset, low, high):
    h = bytearray(375)
    h[0:4] = b"LASF"
    struct.pack_into("<H", h, 6, 0x10)  # WKT bit: required with point formats 6-10
    h[24], h[25] = 1, 4
    h[26:26 + 12] = b"make_big_las"
    struct.pack_into("<HIIBH", h, 94, 375, 375, 0, 6, RECORD.itemsize)
    for a in range(3):
        struct.pack_into("<d", h, 131 + 8 * a, scale)
        struct.pack_into("<d", h, 155 + 8 * a, offset[a])
        struct.pack_into("<dd", h, 179 + 16 * a, high[a], low[a])
    struct.pack_into("<Q", h, 247, count)
    struct.pack_into("<Q", h, 255, count)  # all first returns
    return bytes(h)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scans", nargs="+", help="text scans: x y z label ...")
    parser.add_argument("--out", required=True)
    parser.add_argument("--points", type=int, default=100_000_000)
    parser.add_argument("--class-map", default="")
    parser.add_argument("--gap", type=float, default=10.0, help="metres between copies")
    args = parser.parse_args()

    xyz, labels = read_scan(args.scans, args.class_map)
    n = xyz.shape[0]
    copies = max(1, math.ceil(args.points / n))
    columns = math.ceil(math.sqrt(copies))
    low = np.floor(xyz.min(axis=0))
    extent = np.ceil(xyz.max(axis=0) - low + args.gap)
    scale = 0.001
    # Integer millimetres relative to the scan's whole-metre low corner; copies add whole metres.
    base = np.rint((xyz - low) / scale).astype(np.int64)
    step = (extent[:2] / scale).astype(np.int64)
    rows = math.ceil(copies / columns)
    if max(columns * step[0], rows * step[1], base[:, 2].max()) >= 2**31:
        sys.exit("make_big_las.py: the copies span more than 2^31 mm; fewer points or a smaller --gap")
    total = args.points
    high = [low[0] + (columns * step[0]) * scale, low[1] + (rows * step[1]) * scale, xyz[:, 2].max()]
    temporary = args.out + ".partial"
    records = np.zeros(n, dtype=RECORD)
    records["Z"] = base[:, 2]
    records["returns"] = 0x11  # return 1 of 1
    records["classification"] = labels
    written = 0
    with open(temporary, "wb") as out:
        out.write(header(total, scale, low, low, high))
        for k in range(copies):
            count = min(n, total - written)
            records["X"] = base[:, 0] + (k % columns) * step[0]
            records["Y"] = base[:, 1] + (k // columns) * step[1]
            out.write(records[:count].tobytes())
            written += count
            if k % max(1, copies // 20) == 0:
                print(f"\r{written:,} of {total:,} points", end="", file=sys.stderr, flush=True)
    os.replace(temporary, args.out)
    print(f"\rwrote {args.out}: {total:,} points ({copies} copies of {n:,}, {columns} per row), "
          f"{os.path.getsize(args.out) / 1e9:.2f} GB", file=sys.stderr)


if __name__ == "__main__":
    main()
