"""torch.compile blocks, the eager lean backward, kNN search and the kNN-restricted solver."""

from __future__ import annotations

import pytest
import torch

from identifier import SolverState, solve_graph, solve_graph_knn
from identifier import solver_kernels as K
from identifier.edges import pairwise_sq_dists
from identifier.knn import _brute, knn_points
from identifier.solver_knn import theta_for_degree, to_dense


def _problem(n: int, seed: int, batch: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return pairwise_sq_dists(torch.randn(batch, n, 4, 1, generator=g, dtype=torch.float64))


@pytest.fixture
def dynamo_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """Trace the blocks with dynamo but skip C++ code generation (keeps tests fast)."""
    monkeypatch.setattr(K, "COMPILE_BACKEND", "eager")


@pytest.mark.parametrize("tol", [0.0, 1e-6])
def test_block_path_matches_eager_loop(dynamo_only: None, tol: float) -> None:
    dist = _problem(20, seed=1, batch=3)
    alpha = torch.tensor([0.5, 1.0, 2.0], dtype=torch.float64)
    for iters in (1, 13, 300):
        kw = {"iterations": iters, "tol": tol, "return_state": True}
        ref, st_ref = solve_graph(dist, alpha, 0.4, method="eager", **kw)  # type: ignore[call-overload]
        out, st = solve_graph(dist, alpha, 0.4, method="compile", **kw)  # type: ignore[call-overload]
        assert torch.allclose(out, ref, rtol=1e-12, atol=1e-13)
        assert torch.equal(st.iterations, st_ref.iterations)
        assert torch.equal(st.converged, st_ref.converged)
        assert torch.allclose(st.lam, st_ref.lam, rtol=1e-12, atol=1e-13)


def test_eager_lean_backward_matches_autograd_and_saves_one_byte_per_pair() -> None:
    dist = _problem(12, seed=2).requires_grad_(True)
    alpha = torch.tensor(1.0, dtype=torch.float64, requires_grad=True)
    beta = torch.tensor(0.5, dtype=torch.float64, requires_grad=True)
    lam = torch.full((1, 12), 2.0, dtype=torch.float64)
    start = SolverState(lam, lam, torch.ones(1, dtype=torch.float64), lam, lam)

    def naive(d, a, b):  # plain autograd through Algorithm 1 (reference)
        d2, om, lam_k, lam_p, tau = d + d.transpose(1, 2), lam, lam, lam, 1.0
        mask = 1.0 - torch.eye(12, dtype=torch.float64)
        for _ in range(6):
            deg = (torch.relu(om.unsqueeze(2) + om.unsqueeze(1) - d2) * mask).sum(-1) / (2 * b)
            lip = 11 / b
            v = deg - lip * om
            lam_p, lam_k = lam_k, om - (deg - 0.5 * (v + torch.sqrt(v * v + 4 * a * lip))) / lip
            tau_new = 0.5 * (1 + (1 + 4 * tau * tau) ** 0.5)
            om_next = lam_k + (tau - 1) / tau_new * (lam_k - lam_p)
            om_last, om, tau = om, om_next, tau_new
        return torch.relu(om_last.unsqueeze(2) + om_last.unsqueeze(1) - d2) * mask / (2 * b)

    weights = torch.arange(144.0, dtype=torch.float64).view(1, 12, 12)
    ours = solve_graph(dist, alpha, beta, iterations=6, tol=0.0, state=start, method="eager")
    g1 = torch.autograd.grad((ours * weights).sum(), (dist, alpha, beta))
    g2 = torch.autograd.grad((naive(dist, alpha, beta) * weights).sum(), (dist, alpha, beta))
    for a, b in zip(g1, g2, strict=True):
        assert torch.allclose(a, b, rtol=1e-9, atol=1e-12)
    saved: list[int] = []

    def pack(t: torch.Tensor) -> torch.Tensor:
        saved.append(t.numel() * t.element_size())
        return t

    n, k = 200, 20
    d = _problem(n, seed=3).float().requires_grad_(True)
    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        solve_graph(d, 1.0, 1.0, iterations=k, tol=0.0, method="eager")
    assert sum(saved) / (k * n * n) <= 2.0  # bool mask + O(n) per iteration, one read-out


def test_knn_points_exact_on_clustered_points() -> None:
    g = torch.Generator().manual_seed(4)
    x = torch.cat([torch.rand(3000, 2, generator=g) * 20, 0.2 * torch.randn(2000, 2, generator=g)])
    idx, d2 = knn_points(x, 12, max_pairs=1 << 16)
    _, ref_d = _brute(x, 12)
    assert torch.equal(d2, ref_d)
    assert ((x[idx] - x.unsqueeze(1)) ** 2).sum(-1).sub(d2).abs().max() < 1e-5
    assert not (idx == torch.arange(5000).unsqueeze(1)).any()


def test_knn_solver_matches_full_solver() -> None:
    g = torch.Generator().manual_seed(5)
    x = torch.rand(300, 2, generator=g, dtype=torch.float64) * 8.0
    graph = solve_graph_knn(x, k_prime=16, degree=8, iterations=5000, tol=1e-10)
    a, b = float(graph.alpha[0]), float(graph.beta[0])
    full = solve_graph(pairwise_sq_dists(x[None, :, None]), a, b, iterations=20000, tol=1e-10)[0]
    dense = to_dense(graph)
    assert torch.equal(dense, dense.T) and (dense >= 0).all()
    assert torch.linalg.norm(dense - full) <= 3e-3 * torch.linalg.norm(full)
    degree = (full > 1e-6 * full.max()).sum(-1).double().mean()
    assert 6.0 <= degree <= 10.0  # θ targets 8


def test_knn_solver_dist_input_batched_and_differentiable() -> None:
    dist = _problem(40, seed=6, batch=2).requires_grad_(True)
    alpha = torch.tensor([1.0, 2.0], dtype=torch.float64, requires_grad=True)
    graph = solve_graph_knn(dist=dist, k_prime=39, alpha=alpha, beta=0.5, iterations=3000, tol=0)
    full = solve_graph(dist, alpha, 0.5, iterations=3000, tol=0.0)
    assert torch.allclose(to_dense(graph), full, atol=1e-9)  # k′ = n−1: the full problem
    to_dense(graph).sum().backward()
    assert dist.grad is not None and torch.isfinite(dist.grad).all()
    assert alpha.grad is not None and alpha.grad.abs().sum() > 0


def test_knn_solver_large_n_is_linear_memory() -> None:
    """n = 20000 runs without any n² tensor: every allocation is checked against n²."""
    n = 20000
    x = torch.rand(n, 2, generator=torch.Generator().manual_seed(7)) * 100.0
    big: list[tuple[int, ...]] = []
    from torch.utils._python_dispatch import TorchDispatchMode

    class Watch(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):  # type: ignore[no-untyped-def]
            out = func(*args, **(kwargs or {}))
            for t in out if isinstance(out, (tuple, list)) else (out,):
                if isinstance(t, torch.Tensor) and t.numel() >= n * n // 100:
                    big.append(tuple(t.shape))
            return out

    with Watch():
        graph = solve_graph_knn(x, k_prime=10, iterations=100)
    assert not big, big
    assert graph.weight.shape[0] >= 5 * n and torch.isfinite(graph.weight).all()


def test_theta_for_degree_uniform_rows() -> None:
    ys = torch.arange(1.0, 12.0, dtype=torch.float64).expand(1, 5, 11)  # y_j = j for every node
    theta = theta_for_degree(ys, 4)
    lo, hi = 1 / (5 * (4 * 5 - 10)) ** 0.5, 1 / (4 * (4 * 4 - 10)) ** 0.5
    assert lo <= float(theta) < hi


def test_knn_invalid_input() -> None:
    x = torch.rand(10, 2)
    with pytest.raises(ValueError, match="exactly one of"):
        solve_graph_knn(k_prime=3)
    with pytest.raises(ValueError, match="k_prime must satisfy"):
        solve_graph_knn(x, k_prime=10)
    with pytest.raises(ValueError, match="both alpha and beta"):
        solve_graph_knn(x, k_prime=3, alpha=1.0)
    with pytest.raises(ValueError, match="points must be finite"):
        solve_graph_knn(torch.full((10, 2), float("nan")), k_prime=3)


def test_model_knn_option_close_to_full_and_trains() -> None:

    from synthetic_flock import flock_windows

    from identifier import GraphIdentifier, IdentifierConfig

    cfg = IdentifierConfig().replace(solver={"iterations": 300, "tol": 1e-9})
    torch.manual_seed(0)  # parameter init only
    full = GraphIdentifier(cfg).double()
    knn = GraphIdentifier(cfg.replace(solver={"knn": 20})).double()
    knn.load_state_dict(full.state_dict())
    states, _ = flock_windows(2, 40, torch.Generator().manual_seed(8))
    with torch.no_grad():
        a_full, a_knn = full(states.double()), knn(states.double())
    assert a_knn.shape == (2, 40, 40) and torch.equal(a_knn, a_knn.transpose(1, 2))
    assert torch.linalg.norm(a_knn - a_full) <= 0.05 * torch.linalg.norm(a_full)
    knn(states.double()).sum().backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in knn.encoder.parameters())


def test_knn_block_path_matches_eager(dynamo_only: None) -> None:
    x = torch.rand(60, 2, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    ref = solve_graph_knn(x, k_prime=8, iterations=77, tol=1e-7, method="eager")
    out = solve_graph_knn(x, k_prime=8, iterations=77, tol=1e-7, method="compile")
    assert torch.equal(out.edge_index, ref.edge_index)
    assert torch.allclose(out.weight, ref.weight, rtol=1e-12, atol=1e-14)
    assert torch.equal(out.state.iterations, ref.state.iterations)
