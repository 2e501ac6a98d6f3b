import numpy as np
import pytest
import torch

from fallsafe.learn.numpy_net import numpy_forward


def test_numpy_forward_matches_torch_and_ignores_later_changes():
    torch.manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Linear(5, 8), torch.nn.Tanh(), torch.nn.Linear(8, 8), torch.nn.ReLU(),
        torch.nn.Linear(8, 3),
    )  # fmt: skip
    forward = numpy_forward(net)
    x = np.random.default_rng(0).normal(size=5).astype(np.float32)
    expected = net(torch.from_numpy(x)).detach().numpy()
    np.testing.assert_allclose(forward(x), expected, rtol=1e-5, atol=1e-6)
    with torch.no_grad():  # the copy is taken when made
        net[0].weight.add_(1.0)
    np.testing.assert_allclose(forward(x), expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("layer", [torch.nn.Sigmoid(), torch.nn.LayerNorm(4)])
def test_numpy_forward_refuses_other_layers(layer):
    assert numpy_forward([torch.nn.Linear(4, 4), layer]) is None
