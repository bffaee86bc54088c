"""The report generator: steps run, failures are reported, the report links what was made."""

import pytest

from cchsal.cli import main
from cchsal.experiments import reproduce as rep


def test_report_holds_step_image_caption_and_command(tmp_path):
    results = rep.reproduce(tmp_path, quick=True, only=["fig5"])
    assert [r.status for r in results] == ["ok"]
    md = (tmp_path / "index.md").read_text()
    page = (tmp_path / "index.html").read_text()
    assert "FIGURE 5." in md and "![fig5](fig5.png)" in md
    assert "cchsal reproduce --only fig5" in md
    assert "<img src='fig5.png'" in page
    assert (tmp_path / "fig5.png").stat().st_size > 1000


def test_failed_step_is_reported_and_others_run(tmp_path, monkeypatch):
    def broken(out_dir, quick):
        raise RuntimeError("boom")

    monkeypatch.setitem(rep.STEPS, "fig1", broken)
    results = rep.reproduce(tmp_path, quick=True, only=["fig1", "fig5"])
    assert results[0].status.startswith("failed: RuntimeError: boom")
    assert results[1].status == "ok"
    assert "failed: RuntimeError: boom" in (tmp_path / "index.md").read_text()
    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--only", "fig5", "--quiet"]) == 0


def test_unknown_step():
    with pytest.raises(ValueError, match="unknown step"):
        rep.reproduce("unused", only=["fig99"])


def test_markdown_tables_become_html():
    out = rep._markdown_to_html("## Title\n\n| a | b |\n|---|---|\n| 1 | <2> |\n\ntext")
    assert "<h4>Title</h4>" in out
    assert "<th>a</th>" in out and "<td>&lt;2&gt;</td>" in out and "<p>text</p>" in out
