"""Output writing: staged atomic commits, CSV with units, JSON result documents (io/writers.py)."""

import json
import math

import numpy as np
import pytest

from bendact_cli.io.writers import RunOutput, csv_text, quantity, result_document


def test_nothing_is_written_before_commit(tmp_path):
    out = RunOutput(tmp_path / "run")
    out.csv("a.csv", {"x [m]": [1.0, 2.0]})
    assert not (tmp_path / "run").exists()
    out.json("result.json", {"status": "ok"})
    paths = out.commit()
    assert [p.name for p in paths] == ["a.csv", "result.json"]  # result.json last
    assert (tmp_path / "run" / "a.csv").read_text().splitlines() == ["x [m]", "1", "2"]
    assert not list((tmp_path / "run").glob(".*tmp"))


def test_csv_formats_and_checks_lengths():
    text = csv_text({"s [m]": np.array([0.0, 1 / 3]), "ok": [True, False], "name": ["a", "b"],
                     "v [N]": [float("nan"), 2.0]})
    assert text.splitlines() == ["s [m],ok,name,v [N]", "0,true,a,", "0.3333333333,false,b,2"]
    with pytest.raises(ValueError, match="different lengths"):
        csv_text({"a": [1, 2], "b": [1]})


def test_csv_quoting_and_mixed_columns():
    cols = {"point": np.arange(3), "x [m]": np.array([np.nan, 1e-12, 123456789.123456]),
            "status": np.array(["ok", "error", "ok"], dtype=object),
            "message": np.array(['a, "quoted" message', "line\nbreak", ""], dtype=object),
            "mixed": np.array([1.5, True, "b"], dtype=object)}
    assert csv_text(cols) == ('point,x [m],status,message,mixed\n'
                              '0,,ok,"a, ""quoted"" message",1.5\n'
                              '1,1e-12,error,"line\nbreak",true\n'
                              '2,123456789.1,ok,,b\n')


def test_result_document_is_json_safe():
    doc = result_document("demo", {"a": np.float64(1.5)}, "ok",
                          {"span": quantity(np.float64(3.996), "m"), "bad": quantity(math.inf, "m")},
                          {"total": 0.25})
    text = json.dumps(doc, allow_nan=False)
    back = json.loads(text)
    assert back["summary"]["span"] == {"value": 3.996, "unit": "m"}
    assert back["summary"]["bad"]["value"] is None
    assert back["bendact_version"]
    assert back["status"] == "ok"
