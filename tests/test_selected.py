"""The chosen settings' table: what it says is what the registered methods train with."""

import dataclasses

from darkdrawer.methods.embedding_config import MethodConfig
from darkdrawer.methods.registry import METHODS
from darkdrawer.methods.selected import KEPT, SELECTED


def test_every_embedding_method_trains_with_its_chosen_settings_and_the_defaults():
    embedding = {name: m for name, m in METHODS.items() if hasattr(m, "method_config")}
    assert set(SELECTED) == set(embedding)
    for name, chosen in SELECTED.items():
        config = embedding[name].method_config
        assert {k: getattr(config, k) for k in chosen} == {k: c.value for k, c in chosen.items()}
        others = {f.name for f in dataclasses.fields(MethodConfig)} - set(chosen) - {
            "objective", "touch_input"}  # what the method is, not a setting chosen for it
        assert all(getattr(config, k) == getattr(MethodConfig(), k) for k in others), name


def test_each_choice_names_the_command_of_its_own_method_and_kept_names_real_fields():
    for name, chosen in SELECTED.items():
        for field, (_, command) in chosen.items():
            assert command.startswith(f"darkdrawer reproduce --method {name} --select-on "), field
    fields = {f.name for f in dataclasses.fields(MethodConfig)}
    assert set(KEPT) <= fields
    assert not set(KEPT) & {k for chosen in SELECTED.values() for k in chosen}
