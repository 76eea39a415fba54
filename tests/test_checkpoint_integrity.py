"""A checkpoint with a flipped bit is refused at load, never loaded as a wrong weight."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import load_checkpoint, save_checkpoint


def _saved(tmp_path: Path) -> tuple[Path, dict[str, torch.Tensor]]:
    torch.manual_seed(0)
    model = GraphIdentifier(IdentifierConfig())
    path = save_checkpoint(tmp_path / "model.pt", model, note="extra entries are covered too")
    return path, model.state_dict()


def _weight_offset(data: bytes, state: dict[str, torch.Tensor]) -> tuple[str, int]:
    """A parameter whose bytes are stored verbatim in the zip, and where they start."""
    for name, tensor in state.items():
        raw = tensor.numpy().tobytes()
        if tensor.numel() >= 8 and data.count(raw) == 1:
            return name, data.index(raw)
    raise AssertionError("no parameter found in the file")


def test_a_flipped_exponent_bit_is_refused(tmp_path: Path) -> None:
    path, state = _saved(tmp_path)
    data = bytearray(path.read_bytes())
    _name, at = _weight_offset(bytes(data), state)
    data[at + 3] ^= 0x40  # the top exponent bit of a little-endian float32: ~1e38 times larger
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"is corrupt: its checksum .* does not match"):
        load_checkpoint(path)
    with pytest.raises(ValueError, match="corrupt"):
        GraphIdentifier.from_checkpoint(path)


def test_any_single_bit_flip_is_refused_or_harmless(tmp_path: Path) -> None:
    path, state = _saved(tmp_path)
    clean = path.read_bytes()
    rng = np.random.default_rng(15)
    refused = 0
    for at in rng.choice(len(clean), size=60, replace=False):
        data = bytearray(clean)
        data[at] ^= 1 << int(rng.integers(8))
        path.write_bytes(bytes(data))
        try:
            loaded = load_checkpoint(path)
        except ValueError:
            refused += 1
            continue
        # Loaded: then the flip hit bytes that carry no data (zip bookkeeping).
        assert loaded["note"] == "extra entries are covered too"
        assert all(torch.equal(loaded["model"][k], v) for k, v in state.items()), int(at)
    assert refused > 0


def test_a_legacy_file_without_checksum_still_needs_sane_weights(tmp_path: Path) -> None:
    path, _ = _saved(tmp_path)
    ckpt = torch.load(path, weights_only=True)
    del ckpt["checksum"]  # as written before checksums existed
    torch.save(ckpt, path)
    assert set(load_checkpoint(path)["model"]) == set(ckpt["model"])  # still loads
    first = next(k for k, v in ckpt["model"].items() if v.is_floating_point() and v.numel())
    ckpt["model"][first].view(-1)[0] = 2.3e37
    torch.save(ckpt, path)
    with pytest.raises(ValueError, match=rf"weight '{first}' reaches \|w\| = 2\.3e\+37"):
        load_checkpoint(path)


def test_the_shipped_checkpoints_carry_a_checksum() -> None:
    shipped = sorted(Path(__file__).resolve().parents[1].glob("checkpoints/*.pt"))
    assert shipped
    for path in shipped:
        assert "checksum" in load_checkpoint(path), path.name
