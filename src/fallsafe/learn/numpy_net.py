"""A PyTorch MLP's layers run in NumPy on a copy of their weights: for one observation at
a time, where PyTorch's per-call dispatch costs more than the arithmetic."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np


def numpy_forward(layers: Iterable) -> Callable[[np.ndarray], np.ndarray] | None:
    """The layers (`torch.nn.Linear`, `Tanh`, `ReLU`, applied in order) as a NumPy
    function of one float32 vector, on float32 copies of their weights taken now; None if
    any layer is of another kind."""
    import torch

    activations = {torch.nn.Tanh: np.tanh, torch.nn.ReLU: lambda x: np.maximum(x, 0.0)}
    steps: list = []
    for layer in layers:
        if type(layer) is torch.nn.Linear:
            weight = layer.weight.detach().cpu().numpy().astype(np.float32)
            bias = layer.bias.detach().cpu().numpy().astype(np.float32)
            steps.append((weight, bias))
        elif type(layer) in activations:
            steps.append(activations[type(layer)])
        else:
            return None

    def forward(x: np.ndarray) -> np.ndarray:
        for step in steps:
            x = step(x) if callable(step) else step[0] @ x + step[1]
        return x

    return forward
