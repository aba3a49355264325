"""Every code block of docs/api.md runs, in order, in one namespace (a fresh directory)."""

from __future__ import annotations

import re

import pytest
from conftest import ROOT

PAGE = ROOT / "docs" / "api.md"
BLOCKS = re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), flags=re.S)


def test_the_page_has_code_for_each_job():
    code = "\n".join(BLOCKS)
    jobs = ("vanet.train(", "vanet.save_network(", "vanet.load_network(", "vanet.generate(")
    for call in (*jobs, "vanet.control_arm("):
        assert call in code
    assert "goals=goals" in code and "vanet.solve_poses(" in code


@pytest.mark.slow
def test_every_code_block_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "docs_api"}
    for i, block in enumerate(BLOCKS):
        exec(compile(block, f"{PAGE}[block {i}]", "exec"), namespace)  # noqa: S102 - our own docs
    printed = capsys.readouterr().out
    assert "converged" in printed  # Fig. 8(a) reached G
    assert namespace["solution"].success.all()  # reachable pose goals are reached
    assert float(namespace["result"].weight_error()) < 1e-6  # Fig. 5(b) learned the lengths
