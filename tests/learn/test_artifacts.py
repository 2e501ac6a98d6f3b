import pytest
from pydantic import BaseModel, ConfigDict

from fallsafe.errors import FallsafeError
from fallsafe.learn.artifacts import require_same_config


class Settings(BaseModel):
    model_config = ConfigDict(extra="forbid")  # as fallsafe's configs

    total_steps: int = 100
    learning_rate: float = 3e-4
    added_later: int = 7


def test_a_resume_may_extend_the_budget_and_fills_new_settings_with_defaults():
    saved = {"total_steps": 100, "learning_rate": 3e-4}  # written before added_later existed
    require_same_config("ckpt", saved, Settings(total_steps=500), "total_steps")


def test_a_resume_under_other_settings_names_what_differs():
    saved = Settings().model_dump()
    with pytest.raises(FallsafeError, match="another config .*learning_rate"):
        require_same_config("ckpt", saved, Settings(learning_rate=1e-3), "total_steps")
    with pytest.raises(FallsafeError, match="total_steps"):
        require_same_config("ckpt", saved, Settings(total_steps=5))  # no budget may change
    with pytest.raises(FallsafeError, match="removed_since"):
        require_same_config("ckpt", {**saved, "removed_since": 1}, Settings())
