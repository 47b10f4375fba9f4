#!/usr/bin/python3
"""Runs ukmd-bench and the PyTorch peer scripts (/work/shared/peers/torch) in one go, with the
same thread count, and prints a Markdown table: ours, peer, ratio, % of measured FP32 peak.

usage: bench/compare_torch.py [--bench build/release/bench/ukmd-bench] [--threads 2]
                              [--repetitions 5] [--peers /work/shared/peers/torch] [--rows chamfer,box]

Extending: add a Row to ROWS. A row names our benchmark (its median aggregate is used), the
peer script module, the kwargs its run() takes, and one or more peer record keys (dicts of
record fields); with several keys the fastest peer record is the reference. Timings are
per call; the ratio is peer / ours (higher is better for us). "% peak" is our GFLOPS counter
over BM_PeakFMA at the same thread count, measured in the same run.
"""
import argparse
import json
import os
import re
import subprocess
import sys
from dataclasses import dataclass, field

OPENBLAS = "/usr/lib/x86_64-linux-gnu/openblas-openmp"  # as peers/torch/run_all.py (openblas_Nt)


@dataclass
class Row:
    label: str
    ours: str                 # benchmark name without /real_time; "{t}" is the thread count
    peer_script: str          # module in the peer directory, e.g. "bench_chamfer"
    peer_kwargs: dict         # passed to the module's run()
    peer_keys: list           # record field matches; the fastest matching record wins
    group: str = "misc"
    flops: bool = True        # our benchmark reports GFLOPS
    notes: str = ""
    extra: object = None      # (ours record, peer record) -> str appended to notes


def chamfer_keys(phase, n, b):
    return [{"bench": "chamfer", "variant": v, "phase": phase, "N": n, "B": b}
            for v in ("literal_mm", "nn_gather_mm")]


CHAMFER_PEER = {"sizes": [1024], "batches": [1, 16, 64], "variants": ["literal_mm", "nn_gather_mm"]}
CHAMFER_PEER_2048 = {"sizes": [2048], "batches": [1], "variants": ["literal_mm", "nn_gather_mm"]}

ROWS = [
    Row("chamfer fwd 1024x1024", "BM_Chamfer/1024/1/{t}", "bench_chamfer", CHAMFER_PEER, chamfer_keys("fwd", 1024, 1), "chamfer"),
    Row("chamfer fwd+bwd 1024x1024", "BM_ChamferFwdBwd/1024/1/{t}", "bench_chamfer", CHAMFER_PEER,
        chamfer_keys("fwd+bwd", 1024, 1), "chamfer", notes="peer: grad w.r.t. x only; ours: x and y"),
    Row("chamfer fwd 2048x2048", "BM_Chamfer/2048/1/{t}", "bench_chamfer", CHAMFER_PEER_2048, chamfer_keys("fwd", 2048, 1), "chamfer"),
    Row("chamfer fwd+bwd 2048x2048", "BM_ChamferFwdBwd/2048/1/{t}", "bench_chamfer", CHAMFER_PEER_2048,
        chamfer_keys("fwd+bwd", 2048, 1), "chamfer"),
    Row("chamfer fwd 16 x 1024^2", "BM_Chamfer/1024/16/{t}", "bench_chamfer", CHAMFER_PEER, chamfer_keys("fwd", 1024, 16), "chamfer"),
    Row("chamfer fwd+bwd 16 x 1024^2", "BM_ChamferFwdBwd/1024/16/{t}", "bench_chamfer", CHAMFER_PEER,
        chamfer_keys("fwd+bwd", 1024, 16), "chamfer"),
    Row("chamfer fwd 64 x 1024^2", "BM_Chamfer/1024/64/{t}", "bench_chamfer", CHAMFER_PEER, chamfer_keys("fwd", 1024, 64), "chamfer"),
    Row("chamfer fwd+bwd 64 x 1024^2", "BM_ChamferFwdBwd/1024/64/{t}", "bench_chamfer", CHAMFER_PEER,
        chamfer_keys("fwd+bwd", 1024, 64), "chamfer"),
    Row("box penetration fwd 16 joints x 1024 pts", "BM_BoxPenetration/16/1024/{t}", "bench_boxsdf", {},
        [{"bench": "box_sdf_penetration", "phase": "fwd"}], "box", flops=False,
        notes="ours: 9 steps, §4.5 pen^2 sum; peer: 8 steps, relu(0.01 - sdf) mean"),
    Row("box penetration fwd+bwd 16 joints x 1024 pts", "BM_BoxPenetrationFwdBwd/16/1024/{t}", "bench_boxsdf", {},
        [{"bench": "box_sdf_penetration", "phase": "fwd+bwd"}], "box", flops=False,
        notes="ours also returns d/dpoints, d/dbox"),
] + [
    Row(f"Adam step, {n:.0e} floats", f"BM_AdamStep/{n}/{{t}}", "bench_adam", {"sizes": [n], "reps": 7},
        [{"bench": "adam", "n_params": n}], "adam", flops=False,
        notes="torch.optim.Adam.step(), foreach False and True, fastest kept")
    for n in (1000, 100000, 10000000)
] + [
    Row(f"PointNet {phase} B={b} x 1024 pts", f"BM_PointNet{bm}/{b}/1024/{{t}}", "bench_pointnet",
        {"batches": [16, 64], "variants": ["ukmd"]},
        [{"bench": "pointnet", "variant": "ukmd", "phase": phase, "B": b}], "pointnet",
        notes="the released code's encoder (BN+LReLU after conv3); train step = fwd+bwd+Adam")
    for b in (16, 64) for phase, bm in (("fwd", "Forward"), ("train_step", "TrainStep"))
] + [
    Row(f"motion proxy, 1 hinge group, k=5 x 1024 pts, 800 epochs (peer {v})", "BM_MotionProxy/800", "bench_motion",
        {"groups": [1], "reps": reps, "variant": v}, [{"bench": "motion_proxy", "chamfer_variant": v}], "motion",
        flops=False,
        extra=lambda o, p: (f"final mean Chamfer ours {o['final_chamfer']:.4e} / peer {p['final_loss']:.4e}; "
                            f"axis error ours {o['axis_err_deg']:.2f} / peer {p['axis_err_deg_final_median']:.2f} deg"))
    for v, reps in (("literal_mm", 2), ("nn_gather_mm", 3))
]

PEER_RUNNER = r"""
import json, sys, torch
sys.path.insert(0, sys.argv[1])
torch.set_num_threads(int(sys.argv[2]))
import importlib
mod = importlib.import_module(sys.argv[3])
if hasattr(mod, "check"):
    mod.check()
recs = mod.run(**json.loads(sys.argv[4]))
for r in recs:
    r.pop("all_s", None)
print("@@JSON@@" + json.dumps(recs))
"""


def run_ours(bench, threads, reps, names):
    filt = "|".join(sorted({n.split("/")[0] for n in names} | {"BM_PeakFMA"}))
    cmd = [bench, f"--benchmark_filter=^({filt})/", "--benchmark_format=json",
           f"--benchmark_repetitions={reps}", "--benchmark_report_aggregates_only=true"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    res = {}
    for b in json.loads(out)["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        name = re.sub(r"/iterations:\d+", "", b["run_name"].replace("/real_time", ""))
        scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        res[name] = {"s": b["real_time"] * scale, "gflops": b.get("GFLOPS"),
                     **{k: v for k, v in b.items() if k in ("final_chamfer", "axis_err_deg")}}
    return res


def run_peer(peers, script, kwargs, threads):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), LD_LIBRARY_PATH=OPENBLAS)
    p = subprocess.run(["/usr/bin/python3", "-c", PEER_RUNNER, peers, str(threads), script, json.dumps(kwargs)],
                       check=True, capture_output=True, text=True, env=env, cwd=peers)
    line = [l for l in p.stdout.splitlines() if l.startswith("@@JSON@@")][-1]
    return json.loads(line[len("@@JSON@@"):])


def match(rec, key):
    return all(rec.get(k) == v for k, v in key.items())


def fmt_time(s):
    if s >= 1.0:
        return f"{s:.2f} s"
    return f"{s * 1e3:.3f} ms" if s >= 1e-3 else f"{s * 1e6:.1f} us"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--bench", default=os.path.join(here, "..", "build", "release", "bench", "ukmd-bench"))
    ap.add_argument("--peers", default="/work/shared/peers/torch")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repetitions", type=int, default=5)
    ap.add_argument("--rows", default="", help="comma-separated groups (default: all)")
    args = ap.parse_args()
    groups = set(filter(None, args.rows.split(",")))
    rows = [r for r in ROWS if not groups or r.group in groups]
    t = args.threads
    names = [r.ours.format(t=t) for r in rows]
    ours = run_ours(args.bench, t, args.repetitions, names)
    peak = ours.get(f"BM_PeakFMA/{t}", {}).get("gflops")

    peer_cache = {}
    for r in rows:
        key = (r.peer_script, json.dumps(r.peer_kwargs, sort_keys=True))
        if key not in peer_cache:
            print(f"[compare] peer {r.peer_script} {r.peer_kwargs} ...", file=sys.stderr, flush=True)
            peer_cache[key] = run_peer(args.peers, r.peer_script, r.peer_kwargs, t)

    print(f"threads={t}, ukmd-bench median of {args.repetitions} repetitions, peer median of its own "
          f"repetitions (torch, OpenBLAS); measured FP32 peak (BM_PeakFMA/{t}): "
          f"{peak:.1f} GFLOP/s\n" if peak else "")
    print("| measurement | ours | peer (fastest variant) | peer / ours | ours GFLOP/s | % of peak | notes |")
    print("|---|---|---|---|---|---|---|")
    for r, name in zip(rows, names):
        o = ours.get(name)
        recs = [rec for rec in peer_cache[(r.peer_script, json.dumps(r.peer_kwargs, sort_keys=True))]
                if any(match(rec, k) for k in r.peer_keys)]
        p = min(recs, key=lambda rec: rec["median_s"]) if recs else None
        ratio = f"{p['median_s'] / o['s']:.1f}x" if (o and p) else "-"
        gf = f"{o['gflops']:.1f}" if (o and r.flops and o.get("gflops")) else "-"
        pct = f"{100 * o['gflops'] / peak:.0f}%" if (o and r.flops and o.get("gflops") and peak) else "-"
        pv = f"{fmt_time(p['median_s'])} ({p.get('variant', p.get('bench'))})" if p else "-"
        notes = r.notes + (r.extra(o, p) if (r.extra and o and p) else "")
        print(f"| {r.label} | {fmt_time(o['s']) if o else '-'} | {pv} | {ratio} | {gf} | {pct} | {notes} |")


if __name__ == "__main__":
    main()
