"""Figures and report written from a synthetic run folder: files, determinism, self-containment."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from salrl.reporting.claims import CLAIMS, DOES_NOT_HOLD, VERDICTS, evaluate_claims
from salrl.reporting.figures import FIGURES, write_figures
from salrl.reporting.report import write_report
from salrl.reporting.studies import report_quadrotor
from tests.reporting._synthetic import write_synthetic_run

pytestmark = pytest.mark.slow  # every test reads the fixture that draws all fifteen figures

EXPECTED = [
    *("fig3", "fig4", "fig5a", "fig5b", "fig5c", "fig5d", "fig6a", "fig6b", "fig6c", "fig6d", "fig7"),
    *("fig7_fair", "fig7_crash", "crossings", "fig4_2"),
]
CORRIDOR_CLAIM = {
    "id": "K1",
    "section": "3.5",
    "claim": "Corridor AL reaches about 70 % success",
    "measured": {"success": {"mean": 0.68, "lo": 0.61, "hi": 0.74}},
    "verdict": DOES_NOT_HOLD,
    "rule": "CI of the success rate against 0.7",
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run")
    write_synthetic_run(out, np.random.default_rng(0), n_seeds=3, iterations=4)
    report = report_quadrotor(out, np.random.default_rng(1))
    write_report(
        out,
        report.claims,
        report.figures,
        [{"title": "Corridor study", "text": "Chapter 3 results.", "figures": [out / "figures" / "fig7.png"]}],
        extra_claims=[CORRIDOR_CLAIM],
        manifest=report.manifest,
    )
    return out


def test_every_figure_is_written_as_png_and_svg(run_dir):
    assert list(FIGURES) == EXPECTED
    for stem in EXPECTED:
        png, svg = run_dir / "figures" / f"{stem}.png", run_dir / "figures" / f"{stem}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", stem
        assert png.stat().st_size > 10_000, stem
        text = svg.read_text()
        assert text.lstrip().startswith("<?xml") and "</svg>" in text, stem
        assert "<dc:date>" not in text  # no timestamp: deterministic
    assert not list((run_dir / "figures").glob("*.tmp")) and not list(run_dir.glob(".*tmp"))


def test_svg_output_is_deterministic_and_independent_of_the_other_figures(run_dir, tmp_path):
    for name in ("results.parquet", "manifest.json", "traces.npz"):
        shutil.copy(run_dir / name, tmp_path / name)
    _, figures_rng = np.random.default_rng(1).spawn(2)  # the generator report_quadrotor gave write_figures
    only = ["fig3", "fig5b", "fig4_2"]
    paths = write_figures(tmp_path, figures_rng, only=only)
    assert sorted(p.name for p in paths) == sorted(f"{s}.{e}" for s in only for e in ("png", "svg"))
    for stem in only:
        assert (tmp_path / "figures" / f"{stem}.svg").read_bytes() == (run_dir / "figures" / f"{stem}.svg").read_bytes()
    with pytest.raises(ValueError, match="unknown figures"):
        write_figures(tmp_path, np.random.default_rng(0), only=["fig99"])


def test_a_helper_process_draws_the_same_bytes(run_dir, tmp_path):
    """workers=2 hands the tail of the figures to a second process; every file equals the one-process run's."""
    for name in ("results.parquet", "manifest.json", "traces.npz"):
        shutil.copy(run_dir / name, tmp_path / name)
    _, figures_rng = np.random.default_rng(1).spawn(2)
    only = ["fig3", "fig5a", "fig6b", "fig7", "crossings", "fig4_2"]  # the helper draws the last two
    paths = write_figures(tmp_path, figures_rng, only=only, workers=2)
    assert [p.name for p in paths] == [f"{s}.{e}" for s in only for e in ("png", "svg")]
    for path in paths:
        assert path.read_bytes() == (run_dir / "figures" / path.name).read_bytes(), path.name


def test_the_report_helper_draws_the_same_bytes(run_dir, tmp_path):
    """Inside a drawing_helper block (salrl reproduce's report) the figures are queued, then drawn at the block's
    end, every figure a task of the helper and the parent taking the last ones; every file still equals the
    one-process run's, in the same order, and the set is recorded (a second block draws nothing)."""
    from salrl.reporting.figures import DRAWN_NAME, drawing_helper  # noqa: PLC0415

    for name in ("results.parquet", "manifest.json", "traces.npz"):
        shutil.copy(run_dir / name, tmp_path / name)
    _, figures_rng = np.random.default_rng(1).spawn(2)
    with drawing_helper() as block:
        paths = write_figures(tmp_path, figures_rng, workers=2)
        assert paths == [] and len(block.queued) == 1  # queued, not drawn yet
        assert not (tmp_path / "figures" / DRAWN_NAME).exists()
    assert [p.name for p in paths] == [f"{s}.{e}" for s in EXPECTED for e in ("png", "svg")]
    for path in paths:
        assert path.read_bytes() == (run_dir / "figures" / path.name).read_bytes(), path.name
    with drawing_helper() as block:
        again = write_figures(tmp_path, np.random.default_rng(1).spawn(2)[1], workers=2)
        assert again == paths and not block.queued  # reused at once: nothing queued


def test_a_failure_inside_the_report_block_records_nothing(run_dir, tmp_path):
    from salrl.reporting.figures import DRAWN_NAME, drawing_helper  # noqa: PLC0415

    for name in ("results.parquet", "manifest.json", "traces.npz"):
        shutil.copy(run_dir / name, tmp_path / name)
    with pytest.raises(RuntimeError, match="claims failed"), drawing_helper() as block:
        write_figures(tmp_path, np.random.default_rng(1), only=["fig5a", "fig5b"], workers=2)
        helpers = list(block.pool._processes.values())  # started with the block
        assert helpers
        raise RuntimeError("claims failed")
    assert not (tmp_path / "figures" / DRAWN_NAME).exists()  # the next run draws them
    assert block.pool is None and not any(helper.is_alive() for helper in helpers)


def test_figures_are_drawn_again_only_when_what_they_are_drawn_from_changes(run_dir, tmp_path, monkeypatch):
    import pyarrow.parquet as pq  # noqa: PLC0415

    from salrl.reporting import figures  # noqa: PLC0415

    for name in ("results.parquet", "manifest.json", "traces.npz"):
        shutil.copy(run_dir / name, tmp_path / name)
    drawn: list[list[str]] = []
    original = figures._draw_figures

    def counting(out_dir, root, selected):
        drawn.append([stem for _, stem in selected])
        return original(out_dir, root, selected)

    monkeypatch.setattr(figures, "_draw_figures", counting)

    def draw(seed: int = 1) -> list[Path]:
        return write_figures(tmp_path, np.random.default_rng(seed), only=["fig5b"])

    first = draw()
    reference = {p.name: p.read_bytes() for p in first}
    assert draw() == first and len(drawn) == 1  # unchanged inputs: nothing drawn
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    manifest["timings"] = {"total_seconds": 123.0}  # what every run rewrites and no figure reads
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    assert draw() == first and len(drawn) == 1
    png = tmp_path / "figures" / "fig5b.png"
    png.write_bytes(b"edited by hand")
    draw()
    assert len(drawn) == 2 and png.read_bytes() == reference["fig5b.png"]  # drawn again, to the same bytes
    draw(seed=2)  # another reporting seed: other bootstrap bands
    assert len(drawn) == 3
    table = pq.read_table(tmp_path / "results.parquet")
    perf = table.column("performance").to_numpy().copy()
    perf[0] += 1.0
    pq.write_table(table.set_column(table.column_names.index("performance"), "performance", [perf]),
                   tmp_path / "results.parquet")  # fmt: skip
    draw(seed=2)
    assert len(drawn) == 4
    (tmp_path / "figures" / figures.DRAWN_NAME).unlink()
    draw(seed=2)
    assert len(drawn) == 5 and drawn[-1] == ["fig5b"]


def test_missing_traces_warn_but_still_write_the_figure(run_dir, tmp_path):
    for name in ("results.parquet", "manifest.json"):
        shutil.copy(run_dir / name, tmp_path / name)
    with pytest.warns(UserWarning, match="traces.npz"):
        paths = write_figures(tmp_path, np.random.default_rng(0), only=["fig3"])
    assert all(p.stat().st_size > 0 for p in paths)
    with pytest.raises(FileNotFoundError):
        write_figures(tmp_path / "nowhere", np.random.default_rng(0))


def test_report_md_lists_every_claim_with_its_verdict_and_links_the_figures(run_dir):
    md = (run_dir / "report.md").read_text()
    claims = json.loads((run_dir / "claims.json").read_text())["claims"]
    assert [c["id"] for c in claims] == [cid for cid, _, _ in CLAIMS] + ["K1"]
    rows = {
        line.split("|")[1].strip(): line for line in md.splitlines() if re.match(r"^\| (C\d+(-[a-z-]+)?|K\d) \|", line)
    }
    assert set(rows) == {c["id"] for c in claims}
    for c in claims:
        assert f"**{c['verdict']}**" in rows[c["id"]]
        assert c["verdict"] in VERDICTS
    assert "**does not hold**" in rows["K1"] and "0.68 [0.61, 0.74]" in rows["K1"]
    for stem in EXPECTED:
        assert f"(figures/{stem}.png)" in md and f"(figures/{stem}.svg)" in md
    assert "## Corridor study" in md and "## Run" in md


def test_report_html_is_self_contained_and_embeds_the_figures(run_dir):
    page = (run_dir / "report.html").read_text()
    assert not re.search(r"https?://", page)
    assert "<link" not in page and "<script" not in page and "@import" not in page
    sources = re.findall(r'src="([^"]*)"', page)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)
    assert len(sources) == len(EXPECTED) + 1  # + the corridor section's figure
    for c in json.loads((run_dir / "claims.json").read_text())["claims"]:
        assert f"<td>{c['id']}</td>" in page
    assert page.count('class="verdict does-not-hold"') == 1  # only the corridor claim


def test_write_report_reflects_changed_claims_and_validates_input(run_dir, tmp_path):
    import pyarrow.parquet as pq

    manifest = json.loads((run_dir / "manifest.json").read_text())
    manifest["demonstrations"]["bad"]["performance"] = 150.0
    claims = evaluate_claims(pq.read_table(run_dir / "results.parquet"), manifest, np.random.default_rng(0))
    figs = [run_dir / "figures" / "fig7.png", run_dir / "figures" / "fig7.svg"]
    md, page = write_report(tmp_path, claims, figs, manifest=manifest)
    c3 = next(line for line in md.read_text().splitlines() if line.startswith("| C3 |"))
    assert "**does not hold**" in c3
    assert page.read_text().count("data:image/png;base64,") == 1
    assert json.loads((tmp_path / "claims.json").read_text())["summary"][DOES_NOT_HOLD] >= 1
    with pytest.raises(FileNotFoundError):
        write_report(tmp_path, claims, [tmp_path / "absent.png"])
    with pytest.raises(ValueError, match="lacks"):
        write_report(tmp_path, claims, figs, extra_claims=[{"id": "K9"}])
