"""benchmarks/transfer_assistive_diagnosis.py: the copy of an EAP run with its error input
held at zero."""

from __future__ import annotations

import numpy as np
import pytest
import torch


@pytest.fixture
def diagnosis(import_benchmark):
    return import_benchmark("transfer_assistive_diagnosis")


@pytest.mark.parametrize("representation", ["projected", "full"])
def test_the_copy_gives_zero_error_for_any_input_and_leaves_the_run_alone(
    diagnosis, tmp_path, representation
):
    from fallsafe.methods.transfer.error import ErrorFunction

    torch.manual_seed(0)
    fn = ErrorFunction(5, 2, 3, representation=representation, size=2, hidden=(16,))
    with torch.no_grad():  # a fitted function: inputs and targets of their own scale
        fn.out_mean.copy_(torch.randn(5))
        fn.out_std.copy_(torch.rand(5) + 0.5)
    fn.load_state_dict(fn.state_dict())  # solves the code of no error for these weights
    run = tmp_path / "method-eap_seed-0"
    run.mkdir()
    fn.save(run / "error_function.pt")
    (run / "policy.zip").write_bytes(b"policy")
    rng = np.random.default_rng(0)
    s, a, mu = rng.normal(size=(64, 5)), rng.normal(size=(64, 2)), rng.normal(size=(64, 3))

    copy = diagnosis.with_error_held_at_zero(run, tmp_path / "held" / run.name)

    held = ErrorFunction.load(copy / "error_function.pt")
    np.testing.assert_allclose(held.error(s, a, mu), 0.0, atol=1e-5)
    assert np.abs(ErrorFunction.load(run / "error_function.pt").error(s, a, mu)).max() > 0.01
    assert (copy / "policy.zip").read_bytes() == b"policy"
