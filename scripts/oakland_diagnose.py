#!/usr/bin/env python3
"""Where a finished held-out run (scripts/oakland_heldout.sh) loses pole, and what no choice made
after training can win back. Scored to see: nothing here is a choice, and nothing it prints may
choose a setting (the scoring files decide it).

Usage: scripts/oakland_diagnose.py RUN [--files ac,ae,...] [--dvs PATH] [--data DIR] [--exponents "0 0.5 ..."]
  RUN        the --out folder of a finished oakland_heldout.sh run (RUN/score/ complete)
  --files    the scoring files looked at (default: all of the run's; a subset compares runs that
             scored different files, e.g. one with a file moved to training, like with like)
  --dvs      the dvs program (default build/cli/dvs)
  --data     the Oakland 3-D folder (default: as the run's score/settings.txt says)
  --exponents the exponents A of both kinds of prior correction (default "0 0.5 0.75 1 1.25 1.5 2")

Prints three tables:
  1. the height of each part2 file's facade above its ground (median of the ground points' z), with
     the file's role in the run's fold: a half whose facades stop low never shows the network the top
     of a tall one;
  2. for each scoring file, its facade points classified as pole (and their median height above
     ground), its poles classified as facade, and its poles found: where the pole IoU goes;
  3. the five scoring files scored together under every prior correction (the training files'
     frequencies ^ A, and the file's own priors by EM ^ A), by dvs reweight of the run's classified
     files: the most any correction could give this training. The correction inside dvs classify,
     whose refinement follows the corrected classes, gives about one point more than the same one by
     this route (docs/cli.md, scripts/oakland_ensemble.sh).
Why a script: the numbers of docs/results.md ("What stops fold 2 short of its targets") come from it.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

try:
    import numpy as np
except ImportError:
    sys.exit("oakland_diagnose.py: needs NumPy (Debian: apt-get install python3-numpy; "
             "scripts/install-deps.sh --with-torch installs it)")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = "ac ad ae ag ah ai aj ak al ao".split()
GROUND, FACADE, POLE = 0, 1, 3
PLY_TYPES = {"double": "<f8", "float": "<f4", "int": "<i4", "uint": "<u4", "uchar": "u1",
             "char": "i1", "short": "<i2", "ushort": "<u2"}


def die(message):
    sys.exit(f"oakland_diagnose.py: {message}")


def read_settings(run):
    path = os.path.join(run, "score", "settings.txt")
    if not os.path.isfile(path):
        die(f"{path}: not found (is {run} a finished oakland_heldout.sh run?)")
    settings = {}
    with open(path) as f:
        for line in f:
            key, _, value = line.strip().partition(" ")
            settings[key] = value
    for key in ("train", "val", "score", "data"):
        if key not in settings:
            die(f"{path}: no '{key}' line")
    return settings


def class_of_label(data):
    path = os.path.join(data, "classmap-5.csv")
    if not os.path.isfile(path):
        die(f"{path}: not found (give --data, the Oakland 3-D folder)")
    with open(path) as f:
        mapping = {int(row["fine_id"]): int(row["class_index"]) for row in csv.DictReader(f)}
    return np.vectorize(lambda label: mapping.get(int(label), -1), otypes=[np.int64])


def read_truth(path, to_class):
    xyz_label = np.loadtxt(path, comments="#", usecols=(0, 1, 2, 3))
    return xyz_label[:, 2], to_class(xyz_label[:, 3])


def read_classified_ply(path):
    """z, the label carried from the input, and class of a binary little-endian PLY of dvs classify."""
    with open(path, "rb") as f:
        blob = f.read()
    end = blob.find(b"end_header\n")
    if not blob.startswith(b"ply\n") or end < 0:
        die(f"{path}: not a PLY file")
    header = blob[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        die(f"{path}: expected binary_little_endian PLY")
    fields, count = [], None
    for line in header:
        words = line.split()
        if words[:2] == ["element", "vertex"]:
            count = int(words[2])
        elif words[:1] == ["property"] and count is not None:
            if words[1] not in PLY_TYPES:
                die(f"{path}: property type '{words[1]}' not read here")
            fields.append((words[2], PLY_TYPES[words[1]]))
    names = [name for name, _ in fields]
    for needed in ("z", "label", "class"):
        if needed not in names:
            die(f"{path}: no '{needed}' property")
    vertices = np.frombuffer(blob, dtype=np.dtype(fields), count=count, offset=end + len(b"end_header\n"))
    return vertices["z"], vertices["label"], vertices["class"]


def role(name, settings):
    for key, text in (("train", "train"), ("val", "validate"), ("score", "score")):
        if name in settings[key].split(","):
            return text
    return "-"


def facade_heights(settings, data, to_class):
    print("1. Facade height above ground (m; ground: the median z of the file's ground points)")
    print(f"{'file':<5} {'role':<9} {'facade':>7} {'p50':>6} {'p90':>6} {'max':>6} {'> 10 m':>7}")
    for name in FILES:
        path = os.path.join(data, f"oakland_part2_{name}.xyz_label_conf")
        if not os.path.isfile(path):
            die(f"{path}: not found")
        z, cls = read_truth(path, to_class)
        height = z[cls == FACADE] - np.median(z[cls == GROUND])
        if height.size == 0:
            print(f"{name:<5} {role(name, settings):<9} {0:>7} {'-':>6} {'-':>6} {'-':>6} {0:>7}")
            continue
        print(f"{name:<5} {role(name, settings):<9} {height.size:>7} {np.median(height):>6.1f} "
              f"{np.percentile(height, 90):>6.1f} {height.max():>6.1f} {int((height > 10).sum()):>7}")


def facade_as_pole(run, settings, to_class):
    print("\n2. Scoring files: facade classified as pole, poles classified as facade, and poles found")
    print(f"{'file':<5} {'facade->pole':>12} {'their height p50 (m)':>21} {'pole->facade':>12} {'poles found':>12} {'of':>6}")
    total_wrong = total_missed = total_found = total_poles = 0
    for name in settings["score"].split(","):
        path = os.path.join(run, "score", "classified", f"oakland_part2_{name}.ply")
        if not os.path.isfile(path):
            die(f"{path}: not found (the scoring run unfinished?)")
        z, label, predicted = read_classified_ply(path)
        truth = to_class(label)
        ground = np.median(z[truth == GROUND])
        wrong = (truth == FACADE) & (predicted == POLE)
        found = int(((truth == POLE) & (predicted == POLE)).sum())
        missed = int(((truth == POLE) & (predicted == FACADE)).sum())
        poles = int((truth == POLE).sum())
        height = f"{np.median(z[wrong] - ground):.1f}" if wrong.any() else "-"
        print(f"{name:<5} {int(wrong.sum()):>12} {height:>21} {missed:>12} {found:>12} {poles:>6}")
        total_wrong += int(wrong.sum())
        total_missed += missed
        total_found += found
        total_poles += poles
    print(f"{'all':<5} {total_wrong:>12} {'':>21} {total_missed:>12} {total_found:>12} {total_poles:>6}")


def correction_ceiling(run, settings, data, dvs, exponents):
    print(f"\n3. Scoring files ({settings['score']}) together under every prior correction (by dvs reweight; scored to see)")
    print(f"{'correction':<36} {'mIoU':>6} {'facade':>7} {'pole':>6} {'wire':>6}")
    training = [os.path.join(data, f"oakland_part2_{n}.xyz_label_conf") for n in settings["train"].split(",")]
    scoring = settings["score"].split(",")
    truths = [os.path.join(data, f"oakland_part2_{n}.xyz_label_conf") for n in scoring]
    best = None
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("f", "EM"):
            for a in exponents:
                if kind == "EM" and float(a) == 0:
                    continue  # the same as f ^ 0: no correction
                prior = (["--adapt-priors", "--prior-exponent", a] if kind == "EM"
                         else ["--priors-from", *training, "--prior-exponent", a])
                preds = []
                for name in scoring:
                    source = os.path.join(run, "score", "classified", f"oakland_part2_{name}.ply")
                    target = os.path.join(tmp, f"{name}.ply")
                    done = subprocess.run([dvs, "reweight", source, "-o", target, "--class-map", "oakland3d-5", *prior],
                                          capture_output=True, text=True)
                    if done.returncode != 0:
                        die(f"dvs reweight {source}: {done.stderr.strip()}")
                    preds.append(target)
                scores = os.path.join(tmp, "eval.json")
                done = subprocess.run([dvs, "eval", "--class-map", "oakland3d-5", "--pred", *preds, "--truth", *truths,
                                       "--json", scores], capture_output=True, text=True)
                if done.returncode != 0:
                    die(f"dvs eval: {done.stderr.strip()}")
                with open(scores) as f:
                    result = json.load(f)
                miou = result["mean_iou"]
                iou = {c["name"]: c["iou"] for c in result["classes"]}
                text = f"{'training-file frequencies' if kind == 'f' else 'own priors (EM)'} ^ {a}"
                print(f"{text:<36} {100 * miou:>6.1f} {100 * iou['facade']:>7.1f} "
                      f"{100 * iou['pole']:>6.1f} {100 * iou['wire']:>6.1f}")
                if best is None or miou > best[0]:
                    best = (miou, text)
    print(f"best: {best[1]}, mIoU {100 * best[0]:.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run")
    parser.add_argument("--dvs", default=os.path.join(ROOT, "build", "cli", "dvs"))
    parser.add_argument("--data")
    parser.add_argument("--exponents", default="0 0.5 0.75 1 1.25 1.5 2")
    parser.add_argument("--files")
    args = parser.parse_args()
    settings = read_settings(args.run)
    if args.files:
        for name in args.files.split(","):
            if name not in settings["score"].split(","):
                die(f"--files: '{name}' is not one of the run's scoring files ({settings['score']})")
        settings["score"] = args.files
    data = args.data or settings["data"]
    if not os.access(args.dvs, os.X_OK):
        die(f"{args.dvs}: not found; build first (cmake --build build --target dvs_cli) or give --dvs")
    for a in args.exponents.split():
        try:
            if float(a) < 0:
                raise ValueError
        except ValueError:
            die(f"--exponents: expected numbers >= 0, got '{a}'")
    to_class = class_of_label(data)
    print(f"{args.run}: train {settings['train']}, validate {settings['val']}, score {settings['score']}")
    facade_heights(settings, data, to_class)
    facade_as_pole(args.run, settings, to_class)
    correction_ceiling(args.run, settings, data, args.dvs, args.exponents.split())


if __name__ == "__main__":
    main()
