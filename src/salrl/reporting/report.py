"""The reproduction report: claims table, figures, run summary, as Markdown, HTML and JSON.

:func:`write_report` writes into an output folder

* ``report.md``   — the claims table (claim, thesis section, measured with 95 % CI, verdict),
  the rule behind each verdict, then the figures linked (relative paths into ``figures/``);
* ``report.html`` — the same, self-contained: CSS inline, every figure embedded as a base64
  ``data:`` URI (PNG, or SVG when no PNG exists), no external resource of any kind;
* ``claims.json`` — :func:`salrl.reporting.claims.claims_to_json` of all claims.

Every file is written atomically (temporary file in the same folder, then ``os.replace``).
Every study writes its own report into its folder (:func:`write_study_report`); :func:`write_index`
writes the top-level report that lists every study present and links to each.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from salrl.reporting.claims import VERDICTS, Claim, claims_to_json
from salrl.reporting.figures import FIGURES
from salrl.reporting.studies import StudyReport
from salrl.utils import atomic_write_bytes

__all__ = ["format_measured", "write_index", "write_report", "write_study_report"]

ClaimLike = Claim | Mapping[str, Any]
SectionLike = Mapping[str, Any] | tuple[str, str]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; max-width: 70rem;
       margin: 2rem auto; padding: 0 1rem; color: #1a1a1a; line-height: 1.45; }
h1, h2, h3 { line-height: 1.2; }
table { border-collapse: collapse; width: 100%; margin: 1rem 0; font-size: 0.92rem; }
th, td { border: 1px solid #c8c8c8; padding: 0.4rem 0.55rem; vertical-align: top; text-align: left; }
th { background: #f0f0f0; }
td.measured { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: 0.82rem; }
.verdict { font-weight: 600; white-space: nowrap; padding: 0.1rem 0.4rem; border-radius: 0.25rem; }
.holds { background: #d8eefc; color: #003f6b; }
.does-not-hold { background: #fde0cc; color: #6b2400; }
.inconclusive { background: #eeeeee; color: #333333; }
figure { margin: 1.5rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #e0e0e0; }
figcaption { font-size: 0.9rem; color: #444; margin-top: 0.3rem; }
dl.rules dt { font-weight: 600; margin-top: 0.6rem; }
dl.rules dd { margin-left: 1.2rem; }
"""


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------
# Formatting
# --------------------------------------------------------------------------------------------


def _num(x: Any) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            return "n/a"
        if x.is_integer() and abs(x) < 1e9:
            return str(int(x))
        return f"{x:.4g}" if abs(x) < 1e5 else f"{x:.3e}"
    return str(x)


def format_measured(measured: Mapping[str, Any]) -> list[str]:
    """One ``"name: mean [lo, hi]"`` (or ``"name: value"``) string per measured quantity."""
    out = []
    for name, value in measured.items():
        if isinstance(value, Mapping) and {"mean", "lo", "hi"} <= set(value):
            out.append(f"{name}: {_num(value['mean'])} [{_num(value['lo'])}, {_num(value['hi'])}]")
        elif isinstance(value, Mapping):
            out.append(f"{name}: " + ", ".join(f"{k}={_num(v)}" for k, v in value.items()))
        else:
            out.append(f"{name}: {_num(value)}")
    return out


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _group_figures(figure_paths: Sequence[Path]) -> dict[str, dict[str, Path]]:
    """Stem → {suffix: path}, in the order of first appearance."""
    groups: dict[str, dict[str, Path]] = {}
    for p in map(Path, figure_paths):
        groups.setdefault(p.stem, {})[p.suffix.lower().lstrip(".")] = p
    return groups


def _rel(path: Path, out_dir: Path) -> str:
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(out_dir).resolve())).as_posix()
    except ValueError:  # another drive on Windows
        return Path(path).as_posix()


def _normalise_sections(sections: Sequence[SectionLike] | None) -> list[dict[str, Any]]:
    out = []
    for s in sections or ():
        if isinstance(s, tuple):
            title, text = s
            s = {"title": title, "text": text}
        if "title" not in s:
            raise ValueError(f"an extra section lacks a 'title': {s!r}")
        out.append(
            {
                "title": str(s["title"]),
                "text": str(s.get("text", "")),
                "figures": [Path(p) for p in s.get("figures", ())],
            }
        )
    return out


def _run_summary(manifest: Mapping[str, Any] | None) -> list[str]:
    if not manifest:
        return []
    lines = []
    for key, label in (
        ("seeds", "seeds"),
        ("iterations", "iterations"),
        ("unavoidable_initial_states", "initial states that cannot avoid leaving the range"),
    ):
        if key in manifest:
            lines.append(f"{label}: {_num(manifest[key])}")
    for demo, d in (manifest.get("demonstrations") or {}).items():
        if isinstance(d, Mapping):
            lines.append(f"{demo} demonstration: " + ", ".join(f"{k} = {_num(v)}" for k, v in d.items()))
    versions = manifest.get("versions")
    if isinstance(versions, Mapping) and versions:
        lines.append("versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))
    timings = manifest.get("timings")
    if isinstance(timings, Mapping) and timings:
        flat = {k: v for k, v in timings.items() if not isinstance(v, Mapping)}
        per_unit = timings.get("unit_seconds")
        if isinstance(per_unit, Mapping) and per_unit:
            seconds = list(per_unit.values())
            flat["unit_seconds_mean"] = sum(seconds) / len(seconds)
            flat["unit_seconds_max"] = max(seconds)
        lines.append("timings: " + ", ".join(f"{k} = {_num(v)}" for k, v in flat.items()))
    return lines


def _summary_line(summary: Mapping[str, int]) -> str:
    n = sum(summary.values())
    return f"{n} claims checked: " + ", ".join(f"{summary.get(v, 0)} {v}" for v in VERDICTS) + "."


def _markdown(
    payload: dict[str, Any],
    figures: dict[str, dict[str, Path]],
    sections: list[dict[str, Any]],
    run: list[str],
    out_dir: Path,
    title: str,
    captions: Mapping[str, str],
) -> str:
    lines = [
        f"# {title}",
        "",
        _summary_line(payload["summary"]),
        "Performance is M of eq. 9 (lower is better); intervals are 95 % percentile-bootstrap CIs over seeds.",
        "",
    ]
    if run:
        lines += ["## Run", ""] + [f"- {r}" for r in run] + [""]
    lines += [
        "## Claims",
        "",
        "| ID | Claim | Thesis section | Measured (mean [95 % CI]) | Verdict |",
        "|---|---|---|---|---|",
    ]
    for c in payload["claims"]:
        measured = "<br>".join(_md_cell(m) for m in format_measured(c["measured"]))
        lines.append(
            f"| {c['id']} | {_md_cell(c['claim'])} | {_md_cell(c['section'])} | {measured} | **{c['verdict']}** |"
        )
    lines += ["", "### How each verdict is computed", ""]
    lines += [f"- **{c['id']}** — {c['rule']}" for c in payload["claims"]]
    lines.append("")

    def fig_block(stem: str, files: dict[str, Path]) -> list[str]:
        caption = captions.get(stem, stem)
        main = files.get("png") or files.get("svg") or next(iter(files.values()))
        links = " · ".join(f"[{fmt.upper()}]({_rel(p, out_dir)})" for fmt, p in sorted(files.items()))
        return [f"### {stem}", "", f"![{caption}]({_rel(main, out_dir)})", "", f"{caption} ({links})", ""]

    if figures:
        lines += ["## Figures", ""]
        for stem, files in figures.items():
            lines += fig_block(stem, files)
    for s in sections:
        lines += [f"## {s['title']}", "", s["text"], ""]
        for stem, files in _group_figures(s["figures"]).items():
            lines += fig_block(stem, files)
    return "\n".join(lines).rstrip() + "\n"


def _data_uri(path: Path) -> str:
    mime = {"png": "image/png", "svg": "image/svg+xml", "jpg": "image/jpeg", "jpeg": "image/jpeg", "gif": "image/gif"}
    kind = mime.get(path.suffix.lower().lstrip("."), "application/octet-stream")
    return f"data:{kind};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _html(
    payload: dict[str, Any],
    figures: dict[str, dict[str, Path]],
    sections: list[dict[str, Any]],
    run: list[str],
    title: str,
    captions: Mapping[str, str],
) -> str:
    e = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{e(title)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
        f"<h1>{e(title)}</h1>",
        f"<p>{e(_summary_line(payload['summary']))} Performance is M of eq. 9 (lower is better); intervals "
        "are 95&nbsp;% percentile-bootstrap CIs over seeds.</p>",
    ]
    if run:
        parts += ["<h2>Run</h2>", "<ul>"] + [f"<li>{e(r)}</li>" for r in run] + ["</ul>"]
    parts += [
        "<h2>Claims</h2>",
        "<table>",
        "<thead><tr><th>ID</th><th>Claim</th><th>Thesis section</th>"
        "<th>Measured (mean [95&nbsp;% CI])</th><th>Verdict</th></tr></thead>",
        "<tbody>",
    ]
    for c in payload["claims"]:
        measured = "<br>".join(e(m) for m in format_measured(c["measured"]))
        cls = c["verdict"].replace(" ", "-")
        parts.append(
            f"<tr><td>{e(c['id'])}</td><td>{e(c['claim'])}</td><td>{e(c['section'])}</td>"
            f'<td class="measured">{measured}</td><td><span class="verdict {cls}">{e(c["verdict"])}</span></td></tr>'
        )
    parts += ["</tbody>", "</table>", "<h3>How each verdict is computed</h3>", '<dl class="rules">']
    for c in payload["claims"]:
        parts += [f"<dt>{e(c['id'])}</dt>", f"<dd>{e(c['rule'])}</dd>"]
    parts.append("</dl>")

    def fig_block(stem: str, files: dict[str, Path]) -> list[str]:
        caption = captions.get(stem, stem)
        main = files.get("png") or files.get("svg") or next(iter(files.values()))
        return [
            f'<figure id="{e(stem)}">',
            f'<img src="{_data_uri(main)}" alt="{e(caption)}">',
            f"<figcaption>{e(caption)}</figcaption>",
            "</figure>",
        ]

    if figures:
        parts.append("<h2>Figures</h2>")
        for stem, files in figures.items():
            parts += fig_block(stem, files)
    for s in sections:
        parts.append(f"<h2>{e(s['title'])}</h2>")
        parts += [f"<p>{e(par)}</p>" for par in s["text"].split("\n\n") if par.strip()]
        for stem, files in _group_figures(s["figures"]).items():
            parts += fig_block(stem, files)
    parts += ["</body>", "</html>"]
    return "\n".join(parts) + "\n"


def write_report(
    out_dir: Path,
    claims: Sequence[ClaimLike],
    figure_paths: Sequence[Path],
    extra_sections: Sequence[SectionLike] | None = None,
    *,
    extra_claims: Sequence[ClaimLike] = (),
    manifest: Mapping[str, Any] | None = None,
    title: str = "Self-corrective Apprenticeship Learning: reproduction report",
    captions: Mapping[str, str] | None = None,
) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.html`` and ``claims.json`` into ``out_dir``; return (md, html).

    ``claims`` and ``extra_claims`` may mix :class:`Claim` objects and dicts with the same keys.
    ``extra_sections`` are dicts ``{"title": str, "text": str, "figures": [paths]}`` (or ``(title, text)`` pairs)
    appended after the figures. ``manifest`` (default: ``out_dir/manifest.json`` if present) gives the run
    summary; ``captions`` maps figure stems to captions (default: the quadrotor study's).
    """
    out_dir = Path(out_dir)
    payload = claims_to_json(claims, extra_claims)
    if manifest is None:
        mpath = out_dir / "manifest.json"
        manifest = json.loads(mpath.read_text()) if mpath.is_file() else None
    figures = _group_figures(figure_paths)
    for files in figures.values():
        for p in files.values():
            if not Path(p).is_file():
                raise FileNotFoundError(f"figure {p} does not exist")
    sections = _normalise_sections(extra_sections)
    run = _run_summary(manifest)
    captions = FIGURES if captions is None else captions
    md_path, html_path = out_dir / "report.md", out_dir / "report.html"
    atomic_write_bytes(
        out_dir / "claims.json", (json.dumps(payload, indent=2, ensure_ascii=False) + "\n").encode(), True
    )
    atomic_write_bytes(md_path, _markdown(payload, figures, sections, run, out_dir, title, captions).encode(), True)
    atomic_write_bytes(html_path, _html(payload, figures, sections, run, title, captions).encode(), True)
    return md_path, html_path


def write_study_report(study_dir: Path, report: StudyReport) -> tuple[Path, Path]:
    """One study's ``report.md``, ``report.html`` and ``claims.json`` in its folder."""
    return write_report(
        study_dir, report.claims, report.figures, report.sections, manifest=report.manifest, title=report.title,
        captions=report.captions,
    )  # fmt: skip


def write_index(out: Path, reports: Sequence[StudyReport]) -> Path:
    """The top-level ``report.md``, ``report.html`` and ``claims.json``: every study present, its verdicts and a
    link to its own report. Returns the Markdown path."""
    out = Path(out)
    e = html.escape
    title = "Self-corrective Apprenticeship Learning: reproduction report"
    md = [f"# {title}", "", "Each study has its own report with its figures and the rule behind every verdict.", ""]
    parts = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">', f"<title>{e(title)}</title>",
             f"<style>{_CSS}</style>", "</head>", "<body>", f"<h1>{e(title)}</h1>",
             "<p>Each study has its own report with its figures and the rule behind every verdict.</p>"]  # fmt: skip
    everything: list[dict[str, Any]] = []
    for report in reports:
        claims = report.claims_json()
        everything += [dict(c, study=report.study) for c in claims]
        link = f"{report.study}/report.html"
        md += [f"## {report.title}", "", f"[Full report]({report.study}/report.md)", "", "| ID | Claim | Verdict |",
               "|---|---|---|"]  # fmt: skip
        md += [f"| {c['id']} | {_md_cell(c['claim'])} | **{c['verdict']}** |" for c in claims] + [""]
        parts += [f"<h2>{e(report.title)}</h2>", f'<p><a href="{e(link)}">Full report</a></p>', "<table>",
                  "<thead><tr><th>ID</th><th>Claim</th><th>Verdict</th></tr></thead>", "<tbody>"]  # fmt: skip
        for c in claims:
            cls = c["verdict"].replace(" ", "-")
            parts.append(f'<tr><td>{e(c["id"])}</td><td>{e(c["claim"])}</td><td><span class="verdict {cls}">'
                         f'{e(c["verdict"])}</span></td></tr>')  # fmt: skip
        parts += ["</tbody>", "</table>"]
    parts += ["</body>", "</html>"]
    summary = {v: sum(c["verdict"] == v for c in everything) for v in VERDICTS}
    payload = {"claims": everything, "summary": summary, "studies": [r.study for r in reports]}
    atomic_write_bytes(out / "claims.json", (json.dumps(payload, indent=2, ensure_ascii=False) + "\n").encode(), True)
    atomic_write_bytes(out / "report.html", ("\n".join(parts) + "\n").encode(), True)
    atomic_write_bytes(out / "report.md", ("\n".join(md).rstrip() + "\n").encode(), True)
    return out / "report.md"
