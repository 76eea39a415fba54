"""GraphIdentifier: invariants, any n, learning step, presets, checkpoints."""

from __future__ import annotations

import pytest
import torch
from synthetic_flock import flock_windows

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import load_checkpoint, save_checkpoint
from identifier.losses import paper_loss

CONFIGS = [
    IdentifierConfig(),
    IdentifierConfig.paper_formation(),
    IdentifierConfig.paper_flocking(),
    IdentifierConfig.flocking(),
    IdentifierConfig.formation(),
]
IDS = ["default", "formation", "flocking", "pairwise", "ours_formation"]
FAST = {"solver": {"iterations": 200}}


def _model(cfg: IdentifierConfig, seed: int = 0) -> GraphIdentifier:
    torch.manual_seed(seed)  # parameter init only; tests never draw data from the global RNG
    return GraphIdentifier(cfg.replace(**FAST)).double()


@pytest.mark.parametrize("cfg", CONFIGS, ids=IDS)
def test_equivariance_and_graph_properties(cfg: IdentifierConfig) -> None:
    model = _model(cfg)
    states, _ = flock_windows(2, 12, torch.Generator().manual_seed(0))
    states = states.double()
    perm = torch.randperm(12, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        adj = model(states)
        adj_p = model(states[:, perm])
    assert adj.shape == (2, 12, 12)
    assert torch.allclose(adj_p, adj[:, perm][:, :, perm], atol=1e-8)
    assert torch.equal(adj, adj.transpose(1, 2))
    assert (adj >= 0).all() and (torch.diagonal(adj, dim1=1, dim2=2) == 0).all()


def test_any_n_and_identify_fields() -> None:
    model = _model(IdentifierConfig())
    g = torch.Generator().manual_seed(2)
    for n in (10, 60):
        states, _ = flock_windows(3, n, g)
        ident = model.identify(states.double())
        assert ident.adj.shape == (3, n, n)
        assert ident.alpha.shape == (3,) and (ident.alpha > 0).all() and (ident.beta > 0).all()
        assert ident.solver_state.lam.shape == (3, n)
        warm = model.identify(states.double(), state=ident.solver_state)
        assert warm.adj.shape == (3, n, n) and torch.isfinite(warm.adj).all()


@pytest.mark.parametrize("cfg", CONFIGS, ids=IDS)
def test_one_step_lowers_paper_loss(cfg: IdentifierConfig) -> None:
    # A fixed iteration count (tol = 0) makes the unrolled map smooth in the parameters; with
    # early stopping the stopping iteration can jump under a parameter step.
    torch.manual_seed(3)
    model = GraphIdentifier(cfg.replace(solver={"iterations": 60, "tol": 0.0})).double()
    states, adj = flock_windows(4, 15, torch.Generator().manual_seed(3))
    states, adj = states.double(), adj.double()
    opt = torch.optim.SGD(model.parameters(), lr=1e-4)
    loss0 = paper_loss(model(states), adj).mean()
    opt.zero_grad()
    loss0.backward()
    grads = [p.grad for p in model.encoder.parameters() if p.grad is not None]
    assert grads and any(g.abs().sum() > 0 for g in grads)  # gradients reach the encoder
    if (
        cfg.features.standardize
    ):  # unit-free on flocking windows: |g| ~ 1e6, so step ≤ 1e-4 along −g
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
    opt.step()
    with torch.no_grad():
        loss1 = paper_loss(model(states), adj).mean()
    assert loss1 < loss0


def test_pairwise_calibration_gets_gradient_and_stays_bounded() -> None:
    torch.manual_seed(5)
    cfg = IdentifierConfig.flocking().replace(solver={"iterations": 60, "tol": 0.0})
    model = GraphIdentifier(cfg).double()
    assert model.pairwise is not None and model.calibration is None
    states, adj = flock_windows(4, 15, torch.Generator().manual_seed(5))
    states, adj = states.double(), adj.double()
    out = model(states)
    assert torch.isfinite(out).all() and (out >= 0).all() and (out < 1).all()
    # The MLP's last layer starts at zero, so its hidden layers get gradient from step 2 on.
    opt = torch.optim.SGD(model.pairwise.parameters(), lr=1e-3)
    for _ in range(2):
        opt.zero_grad()
        paper_loss(model(states), adj).mean().backward()
        opt.step()
    for name, p in model.pairwise.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name
    # Coincident robots (Y = 0) and an empty solver graph stay finite.
    w = torch.zeros(1, 3, 3, dtype=torch.float64)
    assert torch.isfinite(model.pairwise(w, torch.zeros_like(w))).all()


def test_checkpoint_without_calibration_field_loads_as_monotone(tmp_path) -> None:
    """Checkpoints written without the ``calibration`` part rebuild the same model."""
    model = _model(IdentifierConfig())
    path = save_checkpoint(tmp_path / "old.pt", model)
    ckpt = torch.load(path, weights_only=False)
    del ckpt["identifier_config"]["calibration"]
    del ckpt["checksum"]  # such files predate checksums too
    torch.save(ckpt, path)
    loaded = GraphIdentifier.from_checkpoint(path).double()
    assert loaded.config.calibration.kind == "monotone" and loaded.pairwise is None
    assert loaded.state_dict().keys() == model.state_dict().keys()
    states, _ = flock_windows(2, 10, torch.Generator().manual_seed(6))
    with torch.no_grad():
        assert torch.equal(loaded(states.double()), model(states.double()))


def test_default_config_learns_flocking_quickly() -> None:
    """A short online run on synthetic bump-proximity windows improves held-out F1 a lot."""
    from identifier.metrics import f1

    torch.manual_seed(0)
    model = GraphIdentifier()
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    g, g_test = torch.Generator().manual_seed(0), torch.Generator().manual_seed(99)
    test_x, test_a = flock_windows(8, 30, g_test)
    with torch.no_grad():
        before = f1(model(test_x), test_a).mean()
    for _ in range(15):
        x, a = flock_windows(8, 30, g)
        loss = paper_loss(model(x), a).mean() / (30 * 29 / 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        after = f1(model(test_x), test_a).mean()
    assert before < 0.6 and after > 0.8


def test_invalid_states() -> None:
    model = _model(IdentifierConfig())
    with pytest.raises(ValueError, match="states must be a"):
        model(torch.zeros(5, 10, 2))
    with pytest.raises(ValueError, match="state dims"):
        model(torch.zeros(1, 5, 10, 3))
    with pytest.raises(ValueError, match="states must be finite"):
        model(torch.full((1, 5, 10, 2), float("nan")))


def test_checkpoint_round_trip(tmp_path) -> None:
    model = _model(IdentifierConfig.paper_flocking())
    path = save_checkpoint(tmp_path / "m.pt", model, step=7)
    loaded = GraphIdentifier.from_checkpoint(path).double()
    assert loaded.config == model.config
    assert load_checkpoint(path)["step"] == 7
    states, _ = flock_windows(1, 8, torch.Generator().manual_seed(4))
    with torch.no_grad():
        assert torch.allclose(loaded(states.double()), model(states.double()))
    assert not list(tmp_path.glob(".*.tmp"))


def test_checkpoint_rejects_bad_files(tmp_path) -> None:
    good = save_checkpoint(tmp_path / "ok.pt", _model(IdentifierConfig()))
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(good.read_bytes()[:100])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        load_checkpoint(trunc)
    other = tmp_path / "other.pt"
    torch.save({"format": "something-else"}, other)
    with pytest.raises(ValueError, match="not a 'swarmgraph-checkpoint' file"):
        load_checkpoint(other)
    ver = tmp_path / "ver.pt"
    torch.save({"format": "swarmgraph-checkpoint", "format_version": 99}, ver)
    with pytest.raises(ValueError, match="format_version 99"):
        load_checkpoint(ver)
