"""One benchmark session: the C++ planners (Google Benchmark) beside scipy.fft.dctn and a
straightforward NumPy matching pursuit over the same dictionary, plus the messages-to-error
table; writes docs/bench/planners.md.

usage: bench_compare.py BUILD_DIR OUT.md [--quick]
"""
import json  # Google Benchmark output, reports
import os  # paths
import platform  # machine line
import subprocess  # the C++ binaries
import sys  # argv
import time  # perf_counter
import timeit  # scipy timing

import numpy as np  # data
import scipy  # version
import scipy.fft  # dctn

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "scripts"))
import naive_mp  # noqa: E402  the NumPy MP

SHAPES = ["identity", "plane", "parabola", "checkers", "peak", "random"]
METHODS = ["sequential", "dct1d", "dct2d", "mp", "mp2d", "omp", "rbf"]


def cxx_bench(build, filt, min_time):
    exe = os.path.join(build, "planners", "bench_planners")
    out = subprocess.run([exe, f"--benchmark_filter={filt}", f"--benchmark_min_time={min_time}",
                          "--benchmark_format=json"], capture_output=True, text=True, check=True)
    res = {}
    for b in json.loads(out.stdout)["benchmarks"]:
        unit = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        res[b["name"]] = b["cpu_time"] * unit
        res[b["name"] + ":real"] = b["real_time"] * unit
        # mp2d's benchmarks measure the process's CPU time (fork_join): "NAME/process_time".
        if b["name"].endswith("/process_time"):
            short = b["name"].removesuffix("/process_time")
            res[short] = b["cpu_time"] * unit
            res[short + ":wall"] = b["real_time"] * unit
    return res


def best_time(fn, min_total=0.2):
    t = timeit.Timer(fn, timer=time.process_time)  # CPU time: the cores are shared
    n, _ = t.autorange()
    n = max(1, int(n * min_total / 0.2))
    return min(t.repeat(repeat=3, number=n)) / n


def rand_shape(r, c, seed=1):
    z = np.random.default_rng(seed).random(r * c)
    return (z - z.min()) / (z.max() - z.min()) - 0.5


def naive_first_term(kind, side):
    """CPU time of the NumPy MP's first term: dictionary + every atom's energy + the best one. The
    NumPy MP recomputes everything for every term, so its next term costs the same."""
    f = rand_shape(side, side)
    t0 = time.process_time()
    if kind == "mp":
        D = naive_mp.dict1d(side * side)
        naive_mp.best1d(f, D)
    else:
        D = naive_mp.dict2d(side, side)
        naive_mp.best2d(f, side, side, D)
    return time.process_time() - t0


def messages_table(build, size):
    exe = os.path.join(build, "planners", "pinarray-plan")
    rows = []
    for shape in SHAPES:
        norm = "above" if shape == "peak" else "paper"
        out = subprocess.run([exe, "--shape", shape, "--size", size, "--method", ",".join(METHODS),
                              "--normalization", norm, "--report", "json"],
                             capture_output=True, text=True, check=True)
        rep = json.loads(out.stdout)
        for m in METHODS:
            r = rep["methods"][m]
            c = lambda k: "-" if k < 0 else str(k)  # noqa: E731
            rows.append((shape, norm, m, c(r["messages_to"]["0.2"]), c(r["messages_to_quantized"]["0.2"]),
                         c(r["messages_to"]["0.05"]), c(r["messages_to_quantized"]["0.05"]),
                         f'{r["errors_quantized"][-1]:.1e}', r["messages"]))
    return rows


def main():
    build, out_md = sys.argv[1], sys.argv[2]
    quick = "--quick" in sys.argv
    mt = "0.05" if quick else "0.2"
    cx = cxx_bench(build, "BM_Dct2d|BM_Mp1dFirstTerm|BM_Mp2dFirstTerm|BM_MpNextTerm", mt)
    lines = []
    P = lines.append
    P("# Planner benchmarks")
    P("")
    P(f"One session: `{' '.join(['python', 'planners/bench/bench_compare.py'] + sys.argv[1:])}` "
      f"({platform.machine()}, {os.cpu_count()} cores shared with other builds; numpy {np.__version__}, "
      f"scipy {scipy.__version__}; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} at the start). "
      "C++ times are Google Benchmark CPU times (FFTW 3, measured plans for the DCT); "
      "Python times are CPU times, the best of 3 repeats (timeit) or one timed run for the slow NumPy MP.")
    P("")
    P("## dct2d vs scipy.fft.dctn (type 2, unnormalized), one transform")
    P("")
    P("pinarray: Makhoul's reordering, one FFTW real 2-D FFT (r2c), one twiddle pass.")
    P("")
    P("| size | pinarray | scipy.fft.dctn | ratio (ours / scipy) |")
    P("|---|---|---|---|")
    for n in (16, 64, 128, 256):
        x = rand_shape(n, n).reshape(n, n)
        ts = best_time(lambda: scipy.fft.dctn(x, type=2))
        tc = cx[f"BM_Dct2d/{n}"]
        P(f"| {n}x{n} | {tc*1e6:.2f} us | {ts*1e6:.2f} us | {tc/ts:.2f}x |")
    P("")
    P("## mp and mp2d vs a straightforward NumPy MP over the same dictionary (matching step only)")
    P("")
    P("First term: all correlations of a new shape + the best atom; the dictionary's tables for the array")
    P("size are built once per process and cached (mp: 'cold' includes building them; FFTW plans stay")
    P("cached like wisdom). Next term: match + subtract + the local update (only the frames the atom")
    P("overlaps), averaged over a random shape's atoms. Pursuit: the same with the continuous refinement")
    P("of each match. All CPU times.")
    P("")
    P("| method | array | atoms | C++ first term | (cold) | NumPy first term | speed-up | C++ next term | C++ terms/s | with pursuit: terms/s | NumPy next term (= its first) | speed-up |")
    P("|---|---|---|---|---|---|---|---|---|---|---|---|")
    sizes = [4, 64, 128]
    for kind in ("mp", "mp2d"):
        for side in sizes:
            # NumPy: 11 s per term for mp at 64x64, minutes at 128x128; mp2d's lean dictionary ~15 s
            # at 128x128 (--quick: up to 4 modules a side)
            nf = None if side > (4 if quick else 128) else naive_first_term(kind, side)
            first = cx[f"BM_{'Mp1d' if kind == 'mp' else 'Mp2d'}FirstTerm/{side}"]
            nxt = cx[f"BM_MpNextTerm<{'false' if kind == 'mp' else 'true'}, false>/{side}"]
            pur = cx[f"BM_MpNextTerm<{'false' if kind == 'mp' else 'true'}, true>/{side}"]
            cold = cx.get(f"BM_Mp1dFirstTermCold/{side}") if kind == "mp" else None
            D = naive_mp.dict1d(side * side) if kind == "mp" else naive_mp.dict2d(side, side)
            atoms = sum(len(d[2]) for d in D) if kind == "mp" else sum(len(d[3]) * len(d[4]) for d in D)
            fmt = lambda t: "not run" if t is None else (f"{t:.2f} s" if t >= 1 else f"{t*1e3:.2f} ms" if t >= 1e-3 else f"{t*1e6:.0f} us")  # noqa: E731
            sp = lambda a, b: "-" if b is None else f"{b/a:.0f}x"  # noqa: E731
            P(f"| {kind} | {side}x{side} | {atoms} | {fmt(first)} | {'-' if cold is None else fmt(cold)} | {fmt(nf)} | "
              f"{sp(first, nf)} | {fmt(nxt)} | {1/nxt:.0f} | {1/pur:.0f} | {fmt(nf)} | {sp(nxt, nf)} |")
            print(lines[-1], flush=True)
    P("")
    P("mp2d spreads the blocks of a full recomputation (a new shape, Mp2D::reset) over the same pool")
    P("(`set_mp_threads`, default: the cores, at most 4): its CPU times above are the whole process's")
    P("(every thread, the pool's spinning included). Wall-clock times of the same runs:")
    P("")
    P("| array | first term (wall) | next term (wall) | terms/s (wall) | with pursuit: terms/s (wall) |")
    P("|---|---|---|---|---|")
    for side in sizes:
        fw = cx[f"BM_Mp2dFirstTerm/{side}:wall"]
        nw = cx[f"BM_MpNextTerm<true, false>/{side}:wall"]
        pw = cx[f"BM_MpNextTerm<true, true>/{side}:wall"]
        P(f"| {side}x{side} | {fw*1e6:.0f} us | {nw*1e6:.0f} us | {1/nw:.0f} | {1/pw:.0f} |")
    P("")
    P("### mp: the first term's latency")
    P("")
    P("A new shape's correlation blocks are independent; `set_mp_threads(n)` (pinarray-plan `--threads`)")
    P("spreads them over n threads, the caller being one (default: the cores, at most 4). One thread:")
    P("CPU time. Two threads: wall time (the latency) and the process's CPU time. Back to back the")
    P("pool's helper is still spinning from the previous shape; after 2 ms without work it sleeps and")
    P("is woken (a service's first shape after a pause), and the caches have cooled.")
    P("")
    P("| array | 1 thread, back to back (CPU) | 2 threads, back to back: wall | (process CPU) | after 2 ms idle, 1 thread: wall | after 2 ms idle, 2 threads: wall |")
    P("|---|---|---|---|---|---|")
    us = lambda t: "-" if t is None else f"{t*1e6:.0f} us"  # noqa: E731
    for side in (64, 128):
        t2 = f"BM_Mp1dFirstTermThreads<false>/{side}/2/process_time/real_time"
        i1 = cx.get(f"BM_Mp1dFirstTermThreads<true>/{side}/1/process_time/real_time:real")
        i2 = cx.get(f"BM_Mp1dFirstTermThreads<true>/{side}/2/process_time/real_time:real")
        P(f"| {side}x{side} | {us(cx[f'BM_Mp1dFirstTerm/{side}'])} | {us(cx.get(t2 + ':real'))} | {us(cx.get(t2))} | {us(i1)} | {us(i2)} |")
    P("")
    P("### mp2d: the first term's latency")
    P("")
    P("The same for mp2d (`BM_Mp2dFirstTermThreads`): on one thread the caller runs every block (wall =")
    P("CPU: the one-core figure); on two, the blocks are shared.")
    P("")
    P("| array | 1 thread, back to back: wall | 2 threads, back to back: wall | (process CPU) | after 2 ms idle, 1 thread: wall | after 2 ms idle, 2 threads: wall |")
    P("|---|---|---|---|---|---|")
    for side in (64, 128):
        b = "BM_Mp2dFirstTermThreads"
        g = lambda idle, n: cx.get(f"{b}<{idle}>/{side}/{n}/process_time/real_time:real")  # noqa: E731
        c2 = cx.get(f"{b}<false>/{side}/2/process_time/real_time")
        P(f"| {side}x{side} | {us(g('false', 1))} | {us(g('false', 2))} | {us(c2)} | {us(g('true', 1))} | {us(g('true', 2))} |")
    P("")
    P("## Messages to reach 20 % and 5 % error (float64 / displayed)")
    P("")
    P("Default options (`pinarray-plan --shape S --size RxC --method ... --report json`), terms = number of")
    P("modules; peak uses the 0..1-above-the-level normalization (`--normalization above`), all others the")
    P("paper's. '-' = not reached within the plan.")
    for size in ("4x4", "16x16"):
        P("")
        P(f"### {size}")
        P("")
        P("| shape | method | 20 % float | 20 % displayed | 5 % float | 5 % displayed | final displayed error | messages |")
        P("|---|---|---|---|---|---|---|---|")
        for r in messages_table(build, size):
            P(f"| {r[0]} | {r[2]} | {r[3]} | {r[4]} | {r[5]} | {r[6]} | {r[7]} | {r[8]} |")
    with open(out_md, "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
