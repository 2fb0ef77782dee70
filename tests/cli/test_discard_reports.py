"""``--force``'s first step (cli.reproduce._discard_reports): a run folder nested in a study (a robustness reading)
loses its run-config.json last, so a forced run cut short never leaves a folder that the next run must refuse."""

from __future__ import annotations

from pathlib import Path

from salrl.cli.reproduce import _discard_reports


def test_a_nested_run_folder_keeps_its_run_config_until_everything_else_is_gone(tmp_path, monkeypatch):
    reading = tmp_path / "robustness" / "pd-deviation"
    (reading / "units").mkdir(parents=True)
    for name in ("results.parquet", "manifest.json", "traces.npz", "run-config.json", "units/sal__bad__s000.npz"):
        (reading / name).write_bytes(b"x")
    (tmp_path / "robustness" / "run-config.json").write_bytes(b"{}")
    removed: list[str] = []
    unlink = Path.unlink

    def recording(self: Path, missing_ok: bool = False) -> None:
        if self.parent == reading:
            removed.append(self.name)
        unlink(self, missing_ok=missing_ok)

    monkeypatch.setattr(Path, "unlink", recording)
    _discard_reports(tmp_path, ("robustness",))
    assert removed[-1] == "run-config.json" and len(removed) == 4
    assert not reading.exists() and (tmp_path / "robustness" / "run-config.json").exists()
