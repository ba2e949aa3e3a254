"""The observation layout's description, as checkpoints and data files record it."""

from __future__ import annotations

import json

import pytest

from envs.layout import LAYOUT_VERSION, ObservationLayout


def test_a_description_reads_back_as_the_same_layout():
    layout = ObservationLayout(3, 5)
    described = layout.describe()
    assert described["version"] == LAYOUT_VERSION and described["size"] == layout.size
    assert [name for name, _ in described["fields"]] == list(layout.shapes)
    # Through JSON, as files store it.
    assert ObservationLayout.from_description(json.loads(json.dumps(described))) == layout


def test_a_description_with_sizes_only_is_read_as_version_1():
    assert LAYOUT_VERSION == 1
    old = {"max_team_size": 4, "max_obstacles": 4, "size": ObservationLayout(4, 4).size}
    assert ObservationLayout.from_description(old) == ObservationLayout(4, 4)


def test_reordered_fields_are_refused_by_name():
    described = ObservationLayout(2, 3).describe()
    fields = described["fields"]
    fields[9], fields[10] = fields[10], fields[9]
    with pytest.raises(
        ValueError,
        match=r"observation field 9 was recorded as 'target_position' of shape \(2,\), this "
        r"library's layout has 'target_known' of shape \(1,\) there",
    ):
        ObservationLayout.from_description(described)


def test_a_missing_field_and_another_version_are_refused():
    described = ObservationLayout(2, 3).describe()
    with pytest.raises(ValueError, match="field 17 was recorded as nothing"):
        ObservationLayout.from_description({**described, "fields": described["fields"][:-1]})
    with pytest.raises(ValueError, match="observation layout version 2; this library's is 1"):
        ObservationLayout.from_description({**described, "version": 2})
    with pytest.raises(ValueError, match="layout entry says size 7"):
        ObservationLayout.from_description({**described, "size": 7})
    with pytest.raises(ValueError, match="malformed observation layout entry"):
        ObservationLayout.from_description({"max_team_size": "two", "max_obstacles": 3})
