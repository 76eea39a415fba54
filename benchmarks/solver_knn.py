"""Benchmark the kNN-restricted solver ``identifier.solve_graph_knn`` up to 10⁶ robots.

Writes benchmarks/results/solver_knn.md. Each size runs in a fresh process (so its peak
resident memory is its own): uniform 2-D positions at 4 robots/m², k′ = 20, target degree 10,
the default tol and iteration cap. Reported: wall and CPU seconds (kNN search, candidate CSR,
dual start, iterations and edge list included), iterations, ms per iteration (from two extra
fixed-length solves, so the fixed costs cancel), candidate edges, and the peak memory above the
process's footprint before the solve, per n·k′. The same-run baseline is the torch path
(``method="eager"``: torch-built candidate table and loop) where it finishes in reasonable time.
The accuracy row compares with the full dense solver at n = 1000.

Run: .venv/bin/python benchmarks/solver_knn.py [--sizes 10000 100000 1000000] [--eager-max N]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import torch

from identifier import solve_graph, solve_graph_knn
from identifier.edges import pairwise_sq_dists
from identifier.solver_knn import to_dense

OUT = Path(__file__).parent / "results" / "solver_knn.md"
K_PRIME, DEGREE = 20, 10

CHILD = r"""
import json, resource, sys, time
import torch
torch.set_num_threads(1)
from identifier import solve_graph_knn
n, method = int(sys.argv[1]), sys.argv[2]
g = torch.Generator().manual_seed(1)
x = torch.rand(n, 2, generator=g) * (n / 4.0) ** 0.5
solve_graph_knn(x[:2000], k_prime=20, degree=10, method=method)  # load the library, warm paths
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
def run(**kw):
    w, c = time.perf_counter(), time.process_time()
    gr = solve_graph_knn(x, k_prime=20, degree=10, method=method, **kw)
    return gr, time.perf_counter() - w, time.process_time() - c
gr, wall, cpu = run()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
_, _, c10 = run(iterations=10, tol=0.0)
_, _, c40 = run(iterations=40, tol=0.0)
print(json.dumps({"wall": wall, "cpu": cpu, "iters": int(gr.state.iterations[0]),
                  "converged": bool(gr.state.converged[0]), "edges": int(gr.weight.numel()),
                  "per_iter_ms": 1e3 * (c40 - c10) / 30, "mem_mb": (peak - rss0) / 1024}))
"""


def child(n: int, method: str) -> dict:
    """One size in a fresh process (see CHILD)."""
    res = subprocess.run(
        [sys.executable, "-c", CHILD, str(n), method], capture_output=True, text=True, check=False
    )
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def accuracy() -> str:
    """Relative weight error against the full dense solver at n = 1000 (float64)."""
    g = torch.Generator().manual_seed(1)
    x = torch.rand(1000, 2, generator=g, dtype=torch.float64) * 15.0
    graph = solve_graph_knn(x, k_prime=K_PRIME, degree=DEGREE, iterations=10000, tol=1e-10)
    a, b = float(graph.alpha[0]), float(graph.beta[0])
    full = solve_graph(pairwise_sq_dists(x[None, :, None]), a, b, iterations=30000, tol=1e-10)[0]
    err = float(torch.linalg.norm(to_dense(graph) - full) / torch.linalg.norm(full))
    deg = float((full > 1e-6 * full.max()).sum(-1).double().mean())
    return (f"n = 1000 (float64, k = {DEGREE}, k′ = {K_PRIME}): relative weight error against "
            f"the full solver {100 * err:.2e} %, average degree {deg:.2f}, "
            f"{int(graph.state.iterations[0])} iterations.")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--eager-max", type=int, default=100_000, help="largest eager baseline")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for n in args.sizes:
        r = child(n, "auto")
        e = child(n, "eager") if n <= args.eager_max else None
        base = f"{e['wall']:.2f} s ({e['wall'] / r['wall']:.1f}× slower)" if e else "not run"
        rows.append(
            f"| {n} | {r['wall']:.2f} | {r['cpu']:.2f} | {r['iters']}"
            f"{'' if r['converged'] else ' (cap)'} | {r['per_iter_ms']:.2f} | {r['edges']} "
            f"| {r['mem_mb']:.0f} MB ({r['mem_mb'] * 2**20 / (n * K_PRIME):.0f} B per n·k′) "
            f"| {base} |"
        )
        print(rows[-1], flush=True)
    acc = accuracy()
    sizes = " ".join(map(str, args.sizes))
    text = "\n".join([
        "# solve_graph_knn benchmark",
        "",
        f"Command: `.venv/bin/python benchmarks/solver_knn.py --sizes {sizes} "
        f"--eager-max {args.eager_max}` (1 thread; shared 2-core machine: wall time is "
        "disturbed by other jobs, CPU time less so).",
        "",
        f"Uniform 2-D robots at 4 per m², float32, k′ = {K_PRIME}, degree {DEGREE} (θ set from "
        "the candidates), default tol 1e-5 (relative KKT residual) and cap 2000; one fresh "
        "process per row. Time includes the exact kNN search, the candidate CSR, θ, the dual "
        "start, the iterations and the edge list. Memory: peak resident set above the process "
        "before the solve.",
        "",
        "| n | wall (s) | CPU (s) | iterations | ms/iteration (CPU) | candidate edges "
        "| peak memory | torch path (`eager`), same run |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        acc,
        "",
    ])  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
