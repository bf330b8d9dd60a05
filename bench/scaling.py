#!/usr/bin/env python3
"""How dvs scales with threads: MS3_DVS inference and training samples/s and `dvs classify` points/s
at 1, 2, 4, ... threads (up to the machine's cores unless --threads says otherwise).

Usage: bench/scaling.py --bench build/bench/dvs_bench_net --dvs build/cli/dvs [--threads 1,2,4,8,16]
                        [--batch 16] [--repetitions 3] [--work DIR] [--length 60]

The network figures are dvs_bench_net's MS3_infer and MS3_train cases (grids voxelized from the
synthetic street) with DVS_THREADS=T, medians of --repetitions runs. The classification figure is
`dvs classify` on a synthetic street (`dvs synth --small --seed 2`, 60 m unless --length) with an MS3_DVS checkpoint
trained for one short epoch on another (`--seed 1`; its weights do not change the work, since
`--no-refine` classifies one centre per 1 m cell whatever the labels), DVS_THREADS=T and
`--threads T`, its `--profile` JSON's points/s and network centres/s. Only the standard library:
runs anywhere the two programs do.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile


def machine():
    model, flags = "unknown", ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name") and model == "unknown":
                    model = line.split(":", 1)[1].strip()
                if line.startswith("flags") and not flags:
                    flags = line.split(":", 1)[1]
    except OSError:
        pass
    simd = "avx512f" if " avx512f" in flags else "avx2" if " avx2" in flags else "other"
    return f"{model}, {os.cpu_count()} logical cores, {simd}"


def network_rates(bench, threads, batch, repetitions):
    env = dict(os.environ, DVS_THREADS=str(threads))
    out = subprocess.run([bench, f"--benchmark_filter=MS3_(infer|train)/{batch}/",
                          f"--benchmark_repetitions={repetitions}", "--benchmark_min_time=0",
                          "--benchmark_format=json"], env=env, check=True, capture_output=True, text=True).stdout
    rates = {"infer": [], "train": []}
    for b in json.loads(out)["benchmarks"]:
        if b.get("run_type") == "iteration":
            rates["infer" if "_infer" in b["name"] else "train"].append(b["samples_per_s"])
    return {k: statistics.median(v) for k, v in rates.items()}


def run(cmd, env=None):
    result = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"scaling.py: {' '.join(cmd)} failed:\n{result.stderr}")
    return result


def classify_rates(dvs, work, threads, repetitions):
    env = dict(os.environ, DVS_THREADS=str(threads))
    points, centres = [], []
    for r in range(repetitions):
        profile = os.path.join(work, f"profile_{threads}_{r}.json")
        run([dvs, "classify", os.path.join(work, "test.ply"), "--model", os.path.join(work, "model.safetensors"),
             "-o", os.path.join(work, f"classified_{threads}.ply"), "--no-refine", "--threads", str(threads),
             "--profile", profile], env)
        with open(profile) as f:
            report = json.load(f)
        points.append(report["points_per_second"])
        centres.append(report["network_centres_per_second"])
    return statistics.median(points), statistics.median(centres)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bench", required=True, help="dvs_bench_net")
    p.add_argument("--dvs", required=True, help="the dvs program")
    cores = os.cpu_count() or 1
    default = [t for t in (1, 2, 4, 8, 16, 32, 64) if t <= cores]
    p.add_argument("--threads", default=",".join(map(str, default)), help="thread counts (default: powers of 2 up to the cores)")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--repetitions", type=int, default=3)
    p.add_argument("--work", help="folder for the streets and the checkpoint (default: a temporary one)")
    p.add_argument("--length", type=float, default=60.0, help="length of the synthetic streets in metres (default 60)")
    args = p.parse_args()
    threads = [int(t) for t in args.threads.split(",")]

    work = args.work or tempfile.mkdtemp(prefix="dvs_scaling_")
    os.makedirs(work, exist_ok=True)
    if not os.path.exists(os.path.join(work, "model.safetensors")):
        for seed, name in ((1, "train.ply"), (2, "test.ply")):
            run([args.dvs, "synth", "--small", "--length", str(args.length), "--seed", str(seed), "-o",
                 os.path.join(work, name)])
        run_dir = os.path.join(work, "run")
        run([args.dvs, "train", "--model", "ms3", "--class-map", "synthetic_street", "--train",
             os.path.join(work, "train.ply"), "--out", run_dir, "--epochs", "1", "--points-per-class", "8",
             "--prior-exponent", "0"])
        os.replace(os.path.join(run_dir, "last.safetensors"), os.path.join(work, "model.safetensors"))

    print(f"machine: {machine()}")
    print(f"MS3_DVS, batch {args.batch}, medians of {args.repetitions}; classify: synthetic street, --no-refine")
    print(f"{'threads':>7} {'infer/s':>9} {'x':>6} {'train/s':>9} {'x':>6} {'points/s':>10} {'x':>6} {'centres/s':>10}")
    base = None
    for t in threads:
        net = network_rates(args.bench, t, args.batch, args.repetitions)
        points, centres = classify_rates(args.dvs, work, t, args.repetitions)
        row = (net["infer"], net["train"], points)
        base = base or row
        print(f"{t:>7} {row[0]:>9.2f} {row[0] / base[0]:>6.2f} {row[1]:>9.2f} {row[1] / base[1]:>6.2f} "
              f"{row[2]:>10.0f} {row[2] / base[2]:>6.2f} {centres:>10.1f}", flush=True)


if __name__ == "__main__":
    main()
