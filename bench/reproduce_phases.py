"""Where the time of ``salrl reproduce`` goes: start-up, each study, the report, and peak memory.

usage: python bench/reproduce_phases.py [--study quadrotor|all] [--runs 3] [--cold] [--json]

Each run is ``salrl reproduce STUDY --out <fresh temporary folder>`` in its own process, as a user runs it. The
command's last line gives each study's and the report's seconds; the wall time of the whole command and of a
refused one (``salrl reproduce --seeds 0``: start-up only) are measured here. Peak memory is the largest sum of
the proportional set sizes of the command and all its processes (the workers: shared library pages counted once
over all of them), sampled every 50 ms from /proc (Linux) in one more run, which is not timed.
``--cold`` empties numba's compile cache before each run (the first run after installing). Medians over the
runs are printed; run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

SUMMARY = re.compile(r"\(([^()]*\d+(?:\.\d+)? s)\)\s*$")


def _pss(pid: int) -> int:
    """Proportional set size of a process in bytes: its private pages plus its share of the pages it shares (the
    libraries every worker maps count once over all of them, not once per process)."""
    for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
        if line.startswith("Pss:"):
            return int(line.split()[1]) * 1024
    return 0


def _tree_memory(root: int) -> int:
    """The summed proportional set size of ``root`` and every descendant (0 for what is not readable)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(entry.name))
    total, stack = 0, [root]
    while stack:
        pid = stack.pop()
        try:
            total += _pss(pid)
        except OSError:
            pass  # it has just exited
        stack.extend(children.get(pid, []))
    return total


def _run(argv: list[str], env: dict[str, str], sample_memory: bool = False) -> tuple[float, int, str]:
    """Wall seconds, peak tree memory (bytes; 0 unless ``sample_memory``) and the last output line of one command.
    Reading every process's memory map costs CPU, so a timed run is not sampled."""
    started = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    peak = 0
    done = threading.Event()

    def sample() -> None:
        nonlocal peak
        while sample_memory and not done.is_set():
            peak = max(peak, _tree_memory(proc.pid))
            done.wait(0.05)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    output, _ = proc.communicate()
    wall = time.perf_counter() - started
    done.set()
    sampler.join()
    lines = [line for line in output.splitlines() if line.strip()]
    return wall, peak, lines[-1] if lines else ""


def _phases(line: str) -> dict[str, float]:
    """``quadrotor 11.2 s, corridor 0.6 s, report 4.1 s`` → their seconds."""
    match = SUMMARY.search(line)
    if match is None:
        raise RuntimeError(f"unexpected last line: {line!r}")
    return {name: float(value) for name, value in re.findall(r"([\w-]+) (\d+(?:\.\d+)?) s", match.group(1))}


def _numba_cache_dirs(root: Path) -> list[Path]:
    return [p for p in root.rglob("__pycache__") if any(p.glob("*.nbi"))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--study", default="all", help="what salrl reproduce runs (default: all, the thesis's)")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--cold", action="store_true", help="empty numba's compile cache before each run")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    salrl = [sys.executable, "-m", "salrl.cli"]
    env = dict(os.environ)
    import salrl as package  # noqa: PLC0415

    source = Path(package.__file__).parent
    records = []
    for _ in range(args.runs):
        if args.cold:
            for folder in _numba_cache_dirs(source):
                for path in [*folder.glob("*.nbi"), *folder.glob("*.nbc")]:
                    path.unlink()
        start_up, _, _ = _run([*salrl, "reproduce", "--seeds", "0"], env)
        out = Path(tempfile.mkdtemp(prefix="salrl-bench-"))
        try:
            wall, peak, line = _run([*salrl, "reproduce", args.study, "--out", str(out / "results")], env)
        finally:
            shutil.rmtree(out, ignore_errors=True)
        records.append({"start_up_s": start_up, "wall_s": wall, **_phases(line)})
    out = Path(tempfile.mkdtemp(prefix="salrl-bench-"))
    try:  # one more run, for its memory only
        _, peak, _ = _run([*salrl, "reproduce", args.study, "--out", str(out / "results")], env, sample_memory=True)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    keys = list(records[0])
    median = {k: statistics.median(r[k] for r in records) for k in keys}
    result = {"study": args.study, "cold": args.cold, "runs": records, "median": median, "peak_mib": peak / 2**20,
              "load_average": list(os.getloadavg()), "cpus": os.cpu_count()}  # fmt: skip
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"salrl reproduce {args.study} ({'cold' if args.cold else 'warm'} numba cache), median of {args.runs} runs")
    for key in keys:
        print(f"  {key.removesuffix('_s'):12s} {median[key]:8.1f} s   " + "  ".join(f"{r[key]:.1f}" for r in records))
    print(f"  peak memory  {peak / 2**20:8.0f} MiB (one more run, sampled every 50 ms)")
    print(f"  load average at the end {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
