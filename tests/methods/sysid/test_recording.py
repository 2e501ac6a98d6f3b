import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.methods.sysid.recording import Recording, load_recording


def _recording(n=3, t=5, j=12):
    rng = np.random.default_rng(0)
    return Recording(
        30.0,
        ("suspended", "ground", "ground")[:n],
        tuple(f"j{i}" for i in range(j)),
        rng.normal(size=(n, t, j)),
        rng.normal(size=(n, t, 2 * j + 2)),
    )


def test_a_recording_survives_a_round_trip(tmp_path):
    r = _recording()
    r.save(tmp_path / "r.npz")
    back = load_recording(tmp_path / "r.npz")
    assert back.protocol == r.protocol and back.joint_names == r.joint_names
    assert back.rate_hz == 30.0
    np.testing.assert_array_equal(back.commands, r.commands)
    np.testing.assert_array_equal(back.states, r.states)
    sub = back.subset([2, 0])
    assert sub.protocol == ("ground", "suspended")
    np.testing.assert_array_equal(sub.states[1], r.states[0])


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda a: a.pop("states"), "lacks \\['states'\\]"),
        (lambda a: a.update(states=a["states"][:, :, :5]), "states of shape"),
        (lambda a: a.update(commands=a["commands"][:, :, :4]), "expected J = 12"),
        (lambda a: a.update(protocol=np.array(["suspended", "flying", "ground"])), "flying"),
        (lambda a: a.update(rate_hz=np.float64(0.0)), "rate_hz"),
        (lambda a: a.update(format_version=np.int64(7)), "format_version"),
        (lambda a: a["states"].__setitem__((0, 0, 0), np.nan), "non-finite"),
    ],
)
def test_a_malformed_recording_is_one_error_naming_what_is_wrong(tmp_path, change, message):
    r = _recording()
    r.save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(FallsafeError, match=message):
        load_recording(tmp_path / "bad.npz")


def test_a_file_that_is_not_a_recording_is_refused(tmp_path):
    (tmp_path / "x.npz").write_text("hello")
    with pytest.raises(FallsafeError, match="not a readable .npz"):
        load_recording(tmp_path / "x.npz")
    with pytest.raises(FallsafeError, match="no such file"):
        load_recording(tmp_path / "missing.npz")
