"""Relay networks (thesis 3.3): a graph of policies that widens the states a task is
solved from. `config.RelayConfig` sets a run; `train.RelayTraining` learns a graph (auto,
manual) or a baseline (nr, cl, one); `graph.RelayGraph` holds it and `RelayController`
runs it."""

from fallsafe.methods.relay.config import RelayConfig, StartSpec
from fallsafe.methods.relay.graph import RelayController, RelayGraph, RelayNode
from fallsafe.methods.relay.train import RelayTraining

__all__ = [
    "RelayConfig",
    "RelayController",
    "RelayGraph",
    "RelayNode",
    "RelayTraining",
    "StartSpec",
]
