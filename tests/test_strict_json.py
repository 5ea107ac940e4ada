"""Every JSON dpdesign writes is strict JSON: no NaN or Infinity; a null says why.

``json.loads`` accepts ``NaN``/``Infinity`` by default; ``parse_constant`` is only called for those
tokens, so a reader that raises there is what ``JSON.parse`` (or any strict reader) does.
"""

import json
import math

import numpy as np

import dpdesign as dp
from dpdesign.cli import main
from dpdesign.examples import example1


def strict_load(text: str):
    def refuse(token):
        raise AssertionError(f"non-standard JSON constant {token}")

    return json.loads(text, parse_constant=refuse)


def nulls_are_explained(record, path="") -> list[str]:
    """Paths of nulls that no '<key>_why' sibling (or a top-level 'null_why') explains."""
    bad = []
    if isinstance(record, dict):
        for key, value in record.items():
            has_null = value is None or (isinstance(value, list) and _holds_null(value))
            if has_null and f"{key}_why" not in record and not isinstance(value, dict) and key not in NULL_BY_DESIGN:
                bad.append(f"{path}/{key}")
            if isinstance(value, (dict, list)):
                bad.extend(nulls_are_explained(value, f"{path}/{key}"))
    elif isinstance(record, list):
        for k, value in enumerate(record):
            bad.extend(nulls_are_explained(value, f"{path}[{k}]"))
    return bad


def _holds_null(values) -> bool:
    return any(v is None or (isinstance(v, list) and _holds_null(v)) for v in values)


#: Keys whose null is a plain "not given" (an option left out), not a missing number.
NULL_BY_DESIGN = {"T", "eps_star", "max_onset", "lyapunov", "weights", "disagreement_ms", "delta", "mu_i"}  # delta, mu_i: Laplace designs


def test_tradeoff_json_is_strict_and_failed_entries_are_null(tmp_path, capsys):
    path = tmp_path / "t.json"
    assert main(["tradeoff", "--example", "1", "--eps", "1:10:4", "--json", str(path)]) == 0
    capsys.readouterr()
    record = strict_load(path.read_text())
    paper = record["rate"]["rate"]["paper"]
    # the paper's recipe has no design at eps* = 1 for Example 1 (its budget condition fails there)
    assert paper[0] is None and all(isinstance(x, float) and math.isfinite(x) for x in paper[1:])
    assert record["rate"]["reasons"]["paper"][0] and "null_why" in record["rate"]
    assert "paper_why" not in record["rate"]["rate"]  # method names stay the only keys there


def test_design_record_with_non_finite_paper_epsilons_is_strict():
    ex = example1()
    # g = 0.6 < l_i = 0.61: the paper's Corollary 5 does not apply; the sound accountant still prices it
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=np.full(10, 0.6), c=ex.c, m=ex.m, alpha=ex.alpha)
    assert not np.any(np.isfinite(d.epsilon_i_paper)) and d.certified
    record = strict_load(json.dumps(d.to_dict(), allow_nan=False))
    assert record["epsilon_i_paper"] == [None] * 10 and "does not apply" in record["epsilon_i_paper_why"]
    assert nulls_are_explained(record) == []
    assert dp.load_design(record).epsilon == d.epsilon


def test_accuracy_record_of_unstable_modes_is_strict():
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    record = strict_load(json.dumps(dp.accuracy(d).to_dict(), allow_nan=False))
    assert record["offset"]["kind"] == "unstable" and record["offset"]["limit"] is None
    assert "unstable" in record["offset"]["limit_why"]
    assert nulls_are_explained(record) == []


def test_bench_json_is_strict(tmp_path, capsys):
    path = tmp_path / "b.json"
    assert main(["bench", "--systems", "3", "--seed", "4", "--methods", "paper,riccati", "--no-progress", "--json", str(path)]) == 0
    capsys.readouterr()
    strict_load(path.read_text())


def test_verification_record_is_strict_json():
    """A verification record with given runs holds a non-finite number (the plan's time per run, undefined when
    no pilot ran): it is written as null with its reason, and the text parses under a strict reader."""
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    record = dp.verify(d, trials=20, steps=30, rng=0, audit_trials=200).to_dict()
    text = json.dumps(record, allow_nan=False)
    again = strict_load(text)
    assert again["holds"] == record["holds"] and nulls_are_explained(again) == []
    assert again["plan"]["seconds_per_run"] is None and "seconds_per_run_why" in again["plan"]
