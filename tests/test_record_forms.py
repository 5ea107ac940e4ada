"""load_design takes a saved design in the three forms it is kept in (the dict, its JSON text, a JSON file's path)
and refuses anything else at the door, naming what it accepts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import dpdesign as dp
from dpdesign.examples import example1


@pytest.fixture(scope="module")
def record() -> dict:
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha)
    return json.loads(json.dumps(d.to_dict()))


def test_dict_json_text_str_path_and_pathlib_path_give_the_same_design(record, tmp_path):
    file = tmp_path / "mine.json"
    file.write_text(json.dumps(record, indent=1), encoding="utf-8")
    forms = [record, json.dumps(record), "  \n" + json.dumps(record), str(file), file]
    for form in forms:
        assert dp.load_design(form).to_dict() == record, type(form).__name__


@pytest.mark.parametrize("bad, found", [
    (b'{"A": 1}', "found a bytes"),
    (42, "found a int"),
    (None, "found a NoneType"),
    ([1, 2], "found a list"),
])
def test_other_types_are_refused_with_the_accepted_forms(bad, found):
    with pytest.raises(dp.DpdesignInputError, match="^data: expected a dict from Design.to_dict\\(\\), its JSON text, or the path") as err:
        dp.load_design(bad)
    assert found in str(err.value)


def test_a_missing_file_is_named(tmp_path):
    missing = tmp_path / "nowhere.json"
    with pytest.raises(dp.DpdesignInputError, match="cannot be read") as err:
        dp.load_design(str(missing))
    assert str(missing) in str(err.value) and "json.dump(design.to_dict(), f)" in str(err.value)


def test_text_and_files_that_are_not_a_json_object_are_refused(tmp_path):
    with pytest.raises(dp.DpdesignInputError, match="^data: expected valid JSON text"):
        dp.load_design('{"A": [1, 2')
    broken = tmp_path / "broken.json"
    broken.write_text("not json", encoding="utf-8")
    with pytest.raises(dp.DpdesignInputError, match="which is not JSON"):
        dp.load_design(broken)
    listed = tmp_path / "list.json"
    listed.write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(dp.DpdesignInputError, match="JSON holding a list"):
        dp.load_design(listed)
