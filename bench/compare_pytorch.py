#!/usr/bin/python3
"""dvs against PyTorch, side by side in one run: MS1/MS3 inference and training samples/s.

Usage: bench/compare_pytorch.py --bench build/bench/dvs_bench_net [--threads 2] [--batch 16] [--iters 5]
                                [--max-isa avx2]

PyTorch (Debian's python3-torch) runs the networks of tools/torch_reference.py, built with the same
layers and names as dvs, on occupancy grids of a street-like scene, with torch.set_num_threads(T);
dvs_bench_net runs with DVS_THREADS=T on grids voxelized from the synthetic street. The script
alternates the two per case and prints medians and the dvs / PyTorch ratio.

--max-isa avx2 measures what an AVX2-only machine would see, on a machine with AVX-512: PyTorch's
oneDNN and ATen kernels are limited to AVX2 (ONEDNN_MAX_CPU_ISA, ATEN_CPU_CAPABILITY), and the dvs
benchmark must have been compiled without AVX-512 (checked: e.g. a build folder configured with
-DDVS_NATIVE=OFF -DCMAKE_CXX_FLAGS="-march=native -mno-avx512f"). The first lines name the machine,
the SIMD code each program runs and the BLAS library PyTorch loaded (its Linear layers use it;
Debian's default is the reference BLAS, OpenBLAS can be chosen for this process with
LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools"))
torch = None  # imported by main(), after --max-isa has set the environment PyTorch reads
ref = None


def torch_rates(name, batch, iters):
    return ref.measure_rates(name, 9, batch, iters)[1]


def loaded_blas():
    """The file behind the libblas.so.3 this process (PyTorch) has mapped: its sgemm is the one
    PyTorch calls (OpenBLAS mapped through LAPACK alone does not serve it), or '?'."""
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                path = line.split()[-1]
                if os.path.basename(path).startswith("libblas.so"):
                    return os.path.realpath(path)
    except OSError:
        pass
    return "?"


def dvs_rates(bench, name, batch, iters, threads):
    env = dict(os.environ, DVS_THREADS=str(threads))
    out = subprocess.run([bench, f"--benchmark_filter={name.upper()}_(infer|train)/{batch}/",
                          f"--benchmark_repetitions={iters}", "--benchmark_min_time=0",
                          "--benchmark_format=json"], env=env, check=True, capture_output=True, text=True).stdout
    report = json.loads(out)
    rates = {"infer": [], "train": []}
    for b in report["benchmarks"]:
        if b.get("run_type") == "iteration":
            kind = "infer" if "_infer" in b["name"] else "train"
            rates[kind].append(b["samples_per_s"])
    return {k: statistics.median(v) for k, v in rates.items()}, report["context"]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bench", required=True, help="path to dvs_bench_net")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--iters", type=int, default=5)
    p.add_argument("--models", default="ms1,ms3")
    p.add_argument("--max-isa", choices=["native", "avx2"], default="native",
                   help="avx2: PyTorch limited to AVX2, and the dvs benchmark checked to run AVX2 code")
    a = p.parse_args()
    if a.max_isa == "avx2":
        os.environ["ONEDNN_MAX_CPU_ISA"] = "AVX2"
        os.environ["DNNL_MAX_CPU_ISA"] = "AVX2"
        os.environ["ATEN_CPU_CAPABILITY"] = "avx2"
    global torch, ref
    import torch as torch_module
    import torch_reference as ref_module
    torch, ref = torch_module, ref_module
    torch.set_num_threads(a.threads)
    for i, name in enumerate(a.models.split(",")):
        t = torch_rates(name, a.batch, a.iters)
        d, context = dvs_rates(a.bench, name, a.batch, a.iters, a.threads)
        if i == 0:  # figures from an AVX2-only and an AVX-512 machine differ: say which this was
            arch = context.get("dvs_simd_arch", "?")
            if a.max_isa == "avx2" and "avx512" in arch:
                sys.exit(f"compare_pytorch.py: --max-isa avx2, but {a.bench} runs {arch}: build it with "
                         '-DDVS_NATIVE=OFF -DCMAKE_CXX_FLAGS="-march=native -mno-avx512f"')
            print(f"machine: {context.get('dvs_cpu_model', '?')}; dvs kernels: {arch}; PyTorch {torch.__version__}")
            isa = "limited to AVX2" if a.max_isa == "avx2" else "the machine's best"
            print(f"PyTorch: oneDNN and ATen kernels {isa}; BLAS {loaded_blas()}")
            print(f"batch {a.batch}, {a.threads} thread(s), medians of {a.iters}")
            print(f"{'case':12} {'PyTorch':>10} {'dvs':>10} {'dvs/PyTorch':>12}")
        for kind in ("infer", "train"):
            print(f"{name.upper() + '_' + kind:12} {t[kind]:10.2f} {d[kind]:10.2f} {d[kind] / t[kind]:12.2f}")


if __name__ == "__main__":
    main()
