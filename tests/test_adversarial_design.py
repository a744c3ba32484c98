"""Adversarial tests of ``hysfuzz design`` (it writes no files): strict JSON of every outcome."""

from __future__ import annotations

import pytest
from adversarial_helpers import strict_json
from cli_helpers import invoke


@pytest.mark.parametrize("args", [["--k", "10", "1"], ["--k", "1e-3", "1e-3"], ["--poles", "-1+2j", "-1-2j"]])
def test_json_is_strict(args):
    r = invoke(["design", *args, "--json"])
    assert r.exit_code == 0, r.output
    d = strict_json(r.stdout)
    assert "k" in d


def test_not_hurwitz_is_one_line():
    from adversarial_helpers import one_line_error

    one_line_error(["design", "--k", "-1", "1", "--json"], "not Hurwitz")
