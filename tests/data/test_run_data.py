"""A run's saved data config: runs saved before data.quality read their data under the
quality rules their data config has now."""

from cpidlm.data.run_data import saved_data_cfg


def test_a_run_saved_without_quality_rules_gets_those_of_its_data_config():
    old = {"name": "ngsim_i80_platoons", "history": 50, "loader": {"path": "x"}}
    filled = saved_data_cfg({"data_cfg": old})
    assert filled["quality"]["repeated_ids"] == "same_vehicle"  # configs/data/ngsim_i80_platoons
    assert "quality" not in old  # the checkpoint's own dict is left alone
    assert {k: v for k, v in filled.items() if k != "quality"} == old


def test_saved_quality_rules_and_unknown_data_are_kept_as_saved():
    own = {"name": "ngsim_i80_platoons", "quality": {"repeated_ids": "error"}}
    assert saved_data_cfg({"data_cfg": own}) == own
    unknown = {"name": "my_own_data", "loader": {}}
    assert saved_data_cfg({"data_cfg": unknown}) == unknown
