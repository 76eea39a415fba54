"""The native kernels (identifier/csrc): built at install, equal to the torch loops, exact
gradients, lean memory, and a warned fallback where they cannot be built."""

from __future__ import annotations

import shutil
import warnings

import pytest
import torch

from identifier import SolverState, native, native_build, solve_graph, solve_graph_knn
from identifier.edges import pairwise_sq_dists
from identifier.knn import _brute
from identifier.knn_native import knn_grid


def _problem(n: int, seed: int, batch: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return pairwise_sq_dists(torch.randn(batch, n, 4, 1, generator=g, dtype=torch.float64))


def _start(bsz: int, n: int, value: float) -> SolverState:
    lam = torch.full((bsz, n), value, dtype=torch.float64)
    one = torch.ones(bsz, dtype=torch.float64)
    return SolverState(lam, lam, one, one.long(), one.bool())


def test_install_built_the_library_from_the_current_sources() -> None:
    if shutil.which("c++") is None and shutil.which("g++") is None:
        pytest.skip("no C++ compiler on this machine: the torch loops are the fallback")
    lib = native_build.HERE / native_build.library_name()
    assert lib.is_file(), "make install / pip install should build identifier/_native*.so"
    assert native_build.embedded_hash(lib) == native_build.source_hash()
    assert native.available()


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_native_loop_matches_eager_loop(dtype: torch.dtype) -> None:
    rtol = 1e-10 if dtype == torch.float64 else 1e-4
    alpha = torch.tensor([0.5, 1.0, 2.0], dtype=dtype)
    stopped = 0
    for n, iters, tol in ((5, 300, 1e-6), (30, 13, 0.0), (31, 400, 1e-3), (101, 120, 1e-2)):
        dist = _problem(n, seed=n, batch=3).to(dtype)
        kw = {"iterations": iters, "tol": tol, "return_state": True}
        ref, st_ref = solve_graph(dist, alpha, 0.4, method="eager", **kw)  # type: ignore[call-overload]
        out, st = solve_graph(dist, alpha, 0.4, method="cpp", **kw)  # type: ignore[call-overload]
        assert float((out - ref).abs().amax()) <= rtol * float(ref.abs().amax())
        assert torch.equal(st.iterations, st_ref.iterations)
        assert torch.equal(st.converged, st_ref.converged)
        for a, b in ((st.lam, st_ref.lam), (st.lam_prev, st_ref.lam_prev), (st.tau, st_ref.tau)):
            assert float((a - b).abs().amax()) <= rtol * float(b.abs().amax())
        # a warm start from the returned state continues identically on both paths
        kw2 = {"iterations": 50, "tol": 0.0, "return_state": True}
        ref2, st_ref2 = solve_graph(dist, alpha, 0.4, state=st_ref, method="eager", **kw2)  # type: ignore[call-overload]
        out2, st2 = solve_graph(dist, alpha, 0.4, state=st, method="cpp", **kw2)  # type: ignore[call-overload]
        assert float((out2 - ref2).abs().amax()) <= rtol * float(ref2.abs().amax())
        assert torch.equal(st2.iterations, st_ref2.iterations)
        stopped += int(st_ref.converged.sum())
    assert stopped > 0  # the stopping test was exercised, not only the cap


@pytest.mark.parametrize(("grad_iterations", "tol"), [(None, 0.0), (None, 1e-4), (7, 1e-3)])
def test_native_unrolled_gradient_equals_eager_unrolled_gradient(
    grad_iterations: int | None, tol: float
) -> None:
    """float64, n = 13 (not a multiple of the sweep's 4 rows), items stopping at different k."""
    dist = (0.1 * _problem(13, seed=2, batch=3)).requires_grad_(True)  # stops within 17-42 it.
    alpha = torch.tensor([1.0, 0.6, 2.0], dtype=torch.float64, requires_grad=True)
    beta = torch.tensor([0.5, 0.9, 0.3], dtype=torch.float64, requires_grad=True)
    weights = torch.randn(
        3, 13, 13, generator=torch.Generator().manual_seed(3), dtype=torch.float64
    )
    grads, iters = [], []
    kw = {"iterations": 60, "tol": tol, "grad_iterations": grad_iterations, "return_state": True}
    for method in ("eager", "cpp"):
        adj, st = solve_graph(dist, alpha, beta, state=_start(3, 13, 2.0), method=method, **kw)  # type: ignore[call-overload]
        grads.append(torch.autograd.grad((adj * weights).sum(), (dist, alpha, beta)))
        iters.append(st.iterations)
    assert torch.equal(iters[0], iters[1])
    if tol > 0 and grad_iterations is None:
        assert len(set(iters[0].tolist())) > 1  # per-item freezing inside the recorded loop
    for ours, ref in zip(grads[1], grads[0], strict=True):
        assert ref.abs().sum() > 0
        torch.testing.assert_close(ours, ref, rtol=1e-10, atol=1e-12)


def test_native_unrolled_gradient_passes_gradcheck() -> None:
    g = torch.Generator().manual_seed(4)
    x = torch.randn(2, 6, 3, 1, generator=g, dtype=torch.float64, requires_grad=True)
    alpha = torch.tensor([1.0, 0.7], dtype=torch.float64, requires_grad=True)
    beta = torch.tensor([0.5, 0.8], dtype=torch.float64, requires_grad=True)

    def fn(pos, a, b):
        return solve_graph(pairwise_sq_dists(pos), a, b, iterations=6, tol=0.0,
                           state=_start(2, 6, 3.0), method="cpp")  # fmt: skip

    assert torch.autograd.gradcheck(fn, (x, alpha, beta), eps=1e-6, atol=1e-5)


def test_native_backward_memory_is_far_below_ten_bytes_per_pair_and_iteration() -> None:
    saved: list[int] = []

    def pack(t: torch.Tensor) -> torch.Tensor:
        saved.append(t.numel() * t.element_size())
        return t

    n, k = 200, 20
    d = _problem(n, seed=3).float().requires_grad_(True)
    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        adj = solve_graph(d, 1.0, 1.0, iterations=k, tol=0.0, method="cpp")
    adj.sum().backward()
    assert d.grad is not None and d.grad.abs().sum() > 0
    assert sum(saved) / (k * n * n) <= 1.0  # O(n) per iteration (tape) + neg once (issue: ≤ 10)


def test_without_a_compiler_the_solvers_warn_once_and_match_the_torch_loop(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    dist = _problem(9, seed=5)
    ref = solve_graph(dist, 1.0, 0.5, iterations=50, method="eager")
    monkeypatch.setattr(native, "_STATE", {})
    monkeypatch.setattr(native_build, "embedded_hash", lambda path: "stale")
    monkeypatch.setattr(native_build, "build", _no_compiler)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        outs = [solve_graph(dist, 1.0, 0.5, iterations=50) for _ in range(3)]
        graph = solve_graph_knn(torch.rand(30, 2, dtype=torch.float64), k_prime=5)
    runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(runtime) == 1 and "native solver kernels are unavailable" in str(runtime[0].message)
    assert all(torch.equal(o, ref) for o in outs)  # the eager loop, bit for bit
    assert graph.weight.numel() > 0
    with pytest.raises(RuntimeError, match="no C\\+\\+ compiler"):
        solve_graph(dist, 1.0, 0.5, method="cpp")


def _no_compiler(dest: object, **_: object) -> None:
    raise RuntimeError("no C++ compiler (set CXX, or install g++)")


def test_a_stale_library_is_rebuilt_not_loaded(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    stale = tmp_path / "stale.so"
    stale.write_bytes(b"\x7fELF..." + native_build.MARK + b"0123456789abcdef")
    assert native_build.embedded_hash(stale) == "0123456789abcdef"
    built: list[object] = []
    real = native_build.HERE / native_build.library_name()
    monkeypatch.setattr(native, "_locations", lambda: [stale])
    monkeypatch.setattr(native_build, "build", lambda dest, **_: built.append(dest) or real)
    lib = native._load()
    assert built == [stale] and hasattr(lib, "sg_dense_run_f64")


def test_method_argument_names_the_back_end() -> None:
    dist = _problem(6, seed=6)
    with pytest.raises(ValueError, match="method must be one of"):
        solve_graph(dist, 1.0, 1.0, method="gpu")  # type: ignore[call-overload]
    with pytest.raises(TypeError, match="compiled"):  # the old spelling is gone, not ignored
        solve_graph(dist, 1.0, 1.0, compiled="cpp")  # type: ignore[call-overload]
    assert torch.equal(solve_graph(dist, 1.0, 1.0, method="cpp"), solve_graph(dist, 1.0, 1.0))


def test_native_grid_knn_is_exact_on_clustered_and_lattice_points() -> None:
    g = torch.Generator().manual_seed(4)
    clustered = torch.cat(
        [torch.rand(3000, 2, generator=g) * 20, 0.2 * torch.randn(2000, 2, generator=g)]
    )
    lattice = torch.stack(torch.meshgrid(torch.arange(40.0), torch.arange(30.0), indexing="ij"), -1)
    line = torch.cat([torch.linspace(0, 1, 900)[:, None], torch.zeros(900, 2)], 1).double()
    for x, k in ((clustered, 12), (lattice.reshape(-1, 2), 8), (line, 5)):
        idx, d2 = knn_grid(x, k)
        _, ref_d = _brute(x, k)
        assert torch.equal(d2, ref_d)
        assert torch.equal(((x[idx] - x.unsqueeze(1)) ** 2).sum(-1), d2)
        assert not (idx == torch.arange(x.shape[0]).unsqueeze(1)).any()


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_native_knn_solver_matches_the_torch_table_path(dtype: torch.dtype) -> None:
    g = torch.Generator().manual_seed(5)
    x = (torch.rand(2, 700, 2, generator=g, dtype=torch.float64) * 12).to(dtype)
    rtol = 1e-10 if dtype == torch.float64 else 1e-4
    for kw in ({"degree": 6}, {"alpha": torch.tensor([0.5, 0.8], dtype=dtype), "beta": 0.3}):
        ref = solve_graph_knn(x, k_prime=12, iterations=400, tol=1e-4, method="eager", **kw)  # type: ignore[arg-type]
        out = solve_graph_knn(x, k_prime=12, iterations=400, tol=1e-4, method="cpp", **kw)  # type: ignore[arg-type]
        assert torch.equal(out.edge_index, ref.edge_index)
        assert float((out.weight - ref.weight).abs().max()) <= rtol * float(ref.weight.max())
        assert torch.equal(out.state.iterations, ref.state.iterations)
        torch.testing.assert_close(out.state.lam, ref.state.lam, rtol=rtol, atol=0.0)
        torch.testing.assert_close(out.alpha, ref.alpha, rtol=rtol, atol=0.0)
        warm = solve_graph_knn(x, k_prime=12, iterations=5, state=out.state.restart(), **kw)  # type: ignore[arg-type]
        assert int(warm.state.iterations.max()) <= 5


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_native_pairwise_distances_equal_the_torch_differences(dtype: torch.dtype) -> None:
    g = torch.Generator().manual_seed(7)
    x = (torch.randn(3, 17, 5, 3, generator=g, dtype=torch.float64) * 1e3).to(dtype)
    x.requires_grad_(True)
    out = pairwise_sq_dists(x)  # the native kernel on CPU
    flat = x.flatten(2)
    ref = (flat.unsqueeze(2) - flat.unsqueeze(1)).pow(2).sum(-1)
    assert torch.equal(out, out.transpose(1, 2)) and not out.diagonal(dim1=1, dim2=2).any()
    eps = torch.finfo(dtype).eps
    assert float((out - ref).detach().abs().max()) <= 8 * eps * float(ref.detach().max())
    weights = torch.randn(3, 17, 17, generator=g, dtype=torch.float64).to(dtype)
    (g_out,) = torch.autograd.grad((out * weights).sum(), x)
    (g_ref,) = torch.autograd.grad((ref * weights).sum(), x)
    assert float((g_out - g_ref).abs().max()) <= 64 * eps * float(g_ref.abs().max())
    small = torch.randn(2, 6, 2, 2, generator=g, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(pairwise_sq_dists, (small,))
