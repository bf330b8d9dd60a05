#!/usr/bin/env python3
"""Where the errors of a classified Oakland 3-D file are: each file's confusion matrix under the
5-class protocol, how often ground is labelled otherwise by the density of its 1 m column, and
what wire is labelled by how near the nearest vegetation is.

    tools/oakland_errors.py [--data DIR] [--eval OUT/eval.json] [--wire-context ac,ad,...]
                            [OUT/classified/oakland_part2_*.ply ...]

Each PLY is a `dvs classify` (or `dvs reweight`, NAME.prior.ply) output, its `class` property,
for the part2 file whose name it begins with, in DIR (default $DVS_DATA_DIR/oakland3d); the truth is mapped with DIR/classmap-5.csv, the table
behind `--class-map oakland3d-5`. With --eval, the summed matrix must equal that `dvs eval`
output's (the run's own scoring), else the script fails: the two readings agree or nothing is
printed as a finding. --wire-context lists, for the named part2 files (their truth alone, e.g.
the training files), how many wire points have vegetation within each of the MS3 grids' reach.
Needs numpy.
"""
import argparse
import csv
import json
import os
import re
import sys

import numpy as np

CLASSES = ["ground", "facade", "vegetation", "pole", "wire"]
# Columns of 1 m x 1 m by their point count: the ground of a mobile scan thins with the distance
# from the scanner (a median column holds 100-150 points near it).
DENSITY_BINS = [(0, 20), (20, 50), (50, 100), (100, None)]
# Wire points by the Chebyshev distance to the nearest vegetation point: within the half-width of
# MS3's 32-voxel grids at 5, 10 and 15 cm (0.8, 1.6, 2.4 m), so in that grid's view, or beyond.
REACH_BINS = [(0.0, 0.8), (0.8, 1.6), (1.6, 2.4), (2.4, None)]
PLY_TYPES = {"double": "<f8", "float": "<f4", "uchar": "u1", "int": "<i4", "uint": "<u4",
             "short": "<i2", "ushort": "<u2", "char": "i1", "float32": "<f4", "float64": "<f8",
             "uint8": "u1", "int32": "<i4", "uint32": "<u4"}


def read_classes(path):
    with open(path, "rb") as f:
        if f.readline().strip() != b"ply":
            sys.exit(f"{path}: not a PLY file")
        fmt, count, props = None, None, []
        while True:
            line = f.readline()
            if not line:
                sys.exit(f"{path}: header without end_header")
            words = line.decode("ascii", "replace").split()
            if not words:
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                if count is not None:
                    break  # properties of a later element are not read
                if words[1] != "vertex":
                    sys.exit(f"{path}: first element is '{words[1]}', expected vertex")
                count = int(words[2])
            elif words[0] == "property" and count is not None:
                if words[1] == "list":
                    sys.exit(f"{path}: list property '{words[-1]}' in the vertex element is not supported")
                props.append((words[2], PLY_TYPES[words[1]]))
            elif words[0] == "end_header":
                break
        if fmt != "binary_little_endian":
            sys.exit(f"{path}: format {fmt}, expected binary_little_endian (as dvs classify writes)")
        if "class" not in [p[0] for p in props]:
            sys.exit(f"{path}: no 'class' property; classify with dvs classify")
        dtype = np.dtype(props)
        data = np.frombuffer(f.read(count * dtype.itemsize), dtype=dtype, count=count)
    return data["class"].astype(np.int64)


def read_truth(path, fine_to_class):
    table = np.loadtxt(path, comments="#")
    labels = table[:, 3].astype(np.int64)
    unknown = sorted(set(labels.tolist()) - set(fine_to_class))
    if unknown:
        sys.exit(f"{path}: label ids {unknown[:5]} not in classmap-5.csv")
    truth = np.array([fine_to_class[i] for i in labels.tolist()], dtype=np.int64)
    return table[:, :3], truth


def column_counts(xyz):
    cells = np.floor(xyz[:, :2]).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    return counts[inverse.reshape(-1)]


def nearest_vegetation(xyz, truth):
    """Chebyshev distance from each wire point to the nearest vegetation point (inf if none)."""
    wire, vegetation = xyz[truth == 4], xyz[truth == 2]
    out = np.full(len(wire), np.inf)
    if len(vegetation):
        for i in range(0, len(wire), 256):
            out[i:i + 256] = np.abs(wire[i:i + 256, None, :] - vegetation[None, :, :]).max(axis=2).min(axis=1)
    return out


def in_bin(values, lo, hi):
    """Mask of values in [lo, hi); hi None: no upper end."""
    return (values >= lo) & (values < (hi if hi is not None else np.inf))


def reach_label(lo, hi):
    return f"{lo:g}-{hi:g} m" if hi is not None else f"{lo:g} m or more"


def print_matrix(matrix):
    print("  truth \\ predicted " + "".join(f"{c:>11}" for c in CLASSES))
    for c, row in zip(CLASSES, matrix):
        print(f"  {c:<18}" + "".join(f"{v:>11}" for v in row))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("predictions", nargs="*", help="dvs classify outputs named oakland_part2_XX.ply")
    parser.add_argument("--data", help="folder of the part2 files and classmap-5.csv")
    parser.add_argument("--eval", help="the dvs eval JSON of the same files, whose matrix must match")
    parser.add_argument("--wire-context", help="part2 names (ac,ad,...) whose wire is listed by the nearest vegetation")
    args = parser.parse_args()
    if not args.predictions and not args.wire_context:
        parser.error("give classified files, --wire-context, or both")
    data = args.data or os.path.join(os.environ.get("DVS_DATA_DIR", "../shared/data"), "oakland3d")
    with open(os.path.join(data, "classmap-5.csv"), newline="") as f:
        fine_to_class = {int(r["fine_id"]): int(r["class_index"]) for r in csv.DictReader(f)}
    if args.wire_context:
        print("wire points by the distance (Chebyshev) to the nearest vegetation point, truth only:")
        print("  file      wire" + "".join(f"{reach_label(lo, hi):>15}" for lo, hi in REACH_BINS))
        for name in args.wire_context.split(","):
            xyz, truth = read_truth(os.path.join(data, f"oakland_part2_{name}.xyz_label_conf"), fine_to_class)
            reach = nearest_vegetation(xyz, truth)
            counts = [int(np.sum(in_bin(reach, lo, hi))) for lo, hi in REACH_BINS]
            print(f"  {name:<6}{sum(counts):>8}" + "".join(f"{v:>15}" for v in counts))
    if not args.predictions:
        return

    names = []
    for pred in args.predictions:
        match = re.match(r"(oakland_part2_[a-z]+)", os.path.basename(pred))
        if not match:
            sys.exit(f"{pred}: expected a name beginning with oakland_part2_XX")
        names.append(match.group(1))
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:  # e.g. NAME.ply and NAME.prior.ply of one run: each file's points would count twice
        sys.exit(f"{', '.join(twice)}: given more than once; pass one classification per file")
    total = np.zeros((5, 5), dtype=np.int64)
    by_density = np.zeros((len(DENSITY_BINS), 5), dtype=np.int64)
    wire_by_reach = np.zeros((len(REACH_BINS), 5), dtype=np.int64)
    for pred, name in zip(args.predictions, names):
        xyz, truth = read_truth(os.path.join(data, name + ".xyz_label_conf"), fine_to_class)
        predicted = read_classes(pred)
        if len(predicted) != len(truth):
            sys.exit(f"{pred}: {len(predicted)} points, its truth file {len(truth)}")
        scored = truth >= 0
        matrix = np.zeros((5, 5), dtype=np.int64)
        np.add.at(matrix, (truth[scored], predicted[scored]), 1)
        total += matrix
        counts = column_counts(xyz)
        ground = truth == 0
        for b, (lo, hi) in enumerate(DENSITY_BINS):
            np.add.at(by_density[b], predicted[ground & in_bin(counts, lo, hi)], 1)
        reach = nearest_vegetation(xyz, truth)
        wire_predicted = predicted[truth == 4]
        for b, (lo, hi) in enumerate(REACH_BINS):
            np.add.at(wire_by_reach[b], wire_predicted[in_bin(reach, lo, hi)], 1)
        print(f"{name}: {int(scored.sum())} scored points")
        print_matrix(matrix)
    print(f"all {len(args.predictions)} file(s):")
    print_matrix(total)
    print("ground points by the point count of their 1 m column, and what they were labelled:")
    print("  points in column   ground points" + "".join(f"{c:>11}" for c in CLASSES))
    for (lo, hi), row in zip(DENSITY_BINS, by_density):
        span = f"{lo}-{hi - 1}" if hi is not None else f"{lo} or more"
        print(f"  {span:<16} {int(row.sum()):>15}" + "".join(f"{v:>11}" for v in row))
    print("wire points by the distance (Chebyshev) to the nearest vegetation point, and what they were labelled:")
    print("  vegetation within   wire points" + "".join(f"{c:>11}" for c in CLASSES))
    for (lo, hi), row in zip(REACH_BINS, wire_by_reach):
        print(f"  {reach_label(lo, hi):<16} {int(row.sum()):>14}" + "".join(f"{v:>11}" for v in row))
    if args.eval:
        with open(args.eval) as f:
            expected = np.array(json.load(f)["matrix"], dtype=np.int64)
        if expected.shape != total.shape or not np.array_equal(expected, total):
            sys.exit(f"the summed matrix differs from {args.eval}'s:\n{expected}")
        print(f"the summed matrix equals {args.eval}'s")


if __name__ == "__main__":
    main()
