"""The README's Python examples run as written."""
import os
import re

from support import ROOT


def test_readme_python_blocks_run(capsys):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 2
    namespace = {}
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        for block in blocks:
            exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert "chains 0, 1, 2 cannot reach it" in out
    assert namespace["real"].is_exact


def _limits_table():
    text = (ROOT / "README.md").read_text()
    table = text[text.index("| limit | default | set by |"):]
    rows = {}
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0].strip("`")] = cells[1]
    return rows


def test_the_readme_limits_are_the_packages():
    """Every limit of deltakins.limits is in the README's table, with its value."""
    from deltakins import limits

    rows = _limits_table()
    names = [n for n in dir(limits) if n.isupper()]
    assert sorted(rows) == sorted(names)
    units = {"MiB": 2**20}
    for name, cell in rows.items():
        m = re.match(r"([\d,.]+)\s*(MiB)?", cell)
        value = float(m.group(1).replace(",", "")) * units.get(m.group(2), 1)
        assert value == getattr(limits, name), (name, cell)


def test_the_readme_check_output_is_the_commands(capsys):
    """The README shows what `deltakins check gcode/check_fails.ngc` prints, line for line."""
    from deltakins.cli import main

    text = (ROOT / "README.md").read_text()
    block = re.search(r"```\n(gcode/check_fails\.ngc:.*?)```", text, re.S).group(1)
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        assert main(["check", "gcode/check_fails.ngc"]) == 1
    finally:
        os.chdir(cwd)
    assert capsys.readouterr().out == block
