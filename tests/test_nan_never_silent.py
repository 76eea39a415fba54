"""NaN never passes silently: a monitor's NaN weights alarm, a metric's NaN threshold refuses."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from identifier import metrics
from training.monitor import LinkMonitor

NOMINAL = np.array([[0, 1, 1, 0], [1, 0, 1, 0], [1, 1, 0, 1], [0, 0, 1, 0]], dtype=float)


class _Scripted:
    """An identifier that returns the nominal graph, NaN on link (0, 1) from window ``bad_at``."""

    def __init__(self, bad_at: int) -> None:
        self.calls, self.bad_at = 0, bad_at

    def __call__(self, states: np.ndarray) -> np.ndarray:
        self.calls += 1
        adj = NOMINAL.copy()
        if self.calls >= self.bad_at:
            adj[0, 1] = adj[1, 0] = np.nan
        return adj


def test_a_nan_weight_after_calibration_raises_an_alarm_on_that_link() -> None:
    monitor = LinkMonitor(NOMINAL, identify=_Scripted(bad_at=4), baseline_windows=3)
    window = np.zeros((4, 10, 2))
    for _ in range(3):
        assert not monitor.update(window).active
    with pytest.warns(RuntimeWarning, match=r"non-finite weights for links \[\(0, 1\)\]"):
        alarms = monitor.update(window)
    assert alarms.active == ((0, 1),) and alarms.raised == ((0, 1),)


def test_a_nan_weight_while_calibrating_is_an_error() -> None:
    monitor = LinkMonitor(NOMINAL, identify=_Scripted(bad_at=2), baseline_windows=3)
    monitor.update(np.zeros((4, 10, 2)))
    with pytest.raises(FloatingPointError, match="baseline window 2"):
        monitor.update(np.zeros((4, 10, 2)))


def test_a_complex_identifier_output_is_refused() -> None:
    monitor = LinkMonitor(NOMINAL, identify=lambda s: NOMINAL * (1 + 1j))
    with pytest.raises(ValueError, match="identify must return a real"):
        monitor.update(np.zeros((4, 10, 2)))


METRICS = [
    ("f1", "threshold"),
    ("f1", "true_threshold"),
    ("f1_at_k", "true_threshold"),
    ("auroc", "true_threshold"),
    ("auprc", "true_threshold"),
]


@pytest.mark.parametrize(("metric", "arg"), METRICS)
@pytest.mark.parametrize("value", [float("nan"), float("inf"), True, 1j, "0.1"])
def test_a_metric_refuses_a_threshold_that_is_no_finite_number(
    metric: str, arg: str, value: object
) -> None:
    adj = torch.rand(2, 5, 5, generator=torch.Generator().manual_seed(0))
    adj = (adj + adj.transpose(1, 2)) / 2
    with pytest.raises(ValueError, match=rf"^{arg} must be a finite real number, got "):
        getattr(metrics, metric)(adj, adj, **{arg: value})


def test_numpy_and_tensor_thresholds_equal_python_ones() -> None:
    adj = torch.rand(2, 5, 5, generator=torch.Generator().manual_seed(1))
    adj = (adj + adj.transpose(1, 2)) / 2
    ref = metrics.f1(adj, adj.flip(0), threshold=0.5)
    assert torch.equal(metrics.f1(adj, adj.flip(0), threshold=np.float32(0.5)), ref)
    assert torch.equal(metrics.f1(adj, adj.flip(0), threshold=torch.tensor(0.5)), ref)
