import numpy as np
import pytest
import torch

from fallsafe.errors import FallsafeError
from fallsafe.files import load_torch
from fallsafe.methods.falling.mixture import MixtureOfActorCritics


class _Payload:
    """Unpickling this runs code: what a hostile checkpoint would carry."""

    ran = False

    def __reduce__(self):
        return (_Payload._run, ())

    @staticmethod
    def _run():
        _Payload.ran = True
        return "ran"


def test_tensors_and_numpy_arrays_load_and_pickled_code_does_not_run(tmp_path):
    good = {"w": torch.ones(2), "low": np.zeros((3, 2), np.float32), "n": [1, 2.5, "x"]}
    torch.save(good, tmp_path / "good.pt")
    back = load_torch(tmp_path / "good.pt")
    assert torch.equal(back["w"], good["w"]) and np.array_equal(back["low"], good["low"])
    assert back["n"] == good["n"]

    torch.save({"state": _Payload()}, tmp_path / "bad.pt")
    with pytest.raises(Exception, match="[Ww]eights only load failed"):
        load_torch(tmp_path / "bad.pt")
    assert not _Payload.ran
    with pytest.raises(FallsafeError, match="is not a falling policy"):
        MixtureOfActorCritics.load(tmp_path / "bad.pt")
    assert not _Payload.ran
