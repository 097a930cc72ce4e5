"""docs/python.md's worked example: its ```python blocks, run in order in one namespace from
the repository root, so that the documented example cannot rot."""

import os
import re


def test_the_worked_example_of_docs_python_md_runs(root, capsys):
    text = (root / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 5
    # Everything the page runs is bound; it once said `stlc.solve` was not (issue 26).
    assert "not bound yet" not in text
    namespace: dict = {}
    cwd = os.getcwd()
    os.chdir(root)
    try:
        for i, block in enumerate(blocks):
            exec(compile(block, f"docs/python.md block {i + 1}", "exec"), namespace)
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert "['comfort'] 60.0" in out
    assert "stlc::check::unknown_name" in out
    assert namespace["closed"]["comfort"].satisfied
    assert "optimal 0.5" in out
    assert namespace["solution"].verified
    assert "stlc::monitor::period_mismatch" in out
    assert max(d.sample for d in namespace["hosted"]) == 10
