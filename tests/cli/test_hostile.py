"""Malformed input, as a hostile new user would type it, through the real command line.

Every case of :data:`CASES` runs ``salrl`` in its own process (forked from a pre-imported interpreter,
``_cli_server.py``: a real process with its own exit status, stdout, stderr and process group) in a sandbox
folder, and must end with

* exit code 2;
* exactly one line on stderr starting ``error:`` (for usage errors the parser catches: click's own format, one
  boxed ``Error`` message; CLARIFICATIONS 13), naming what was wrong (``must``);
* no ``Traceback`` and no ``Exception ignored`` anywhere in the output;
* the sandbox tree (every file's size and bytes, every folder, the temp folder included) exactly as it was:
  a refused command writes nothing and leaves nothing behind;
* no process of the case left running.

The concurrency, foreign-folder, resume and leftover tests, which run the real ``python -m salrl.cli``, are in
``test_lifecycle.py``.
"""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from tests.cli._sandbox import ENV, RQ, TINY_TRAIN, R, foreign, snapshot

SERVER = Path(__file__).with_name("_cli_server.py")


# --------------------------------------------------------------------------------------------- the server
class Server:
    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(SERVER)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=ENV, text=True
        )

    def run(self, argv: list[str], cwd: Path, timeout: float = 120) -> tuple[int | str, str, str, bool]:
        out, err = cwd / ".case-stdout", cwd / ".case-stderr"
        request = {"argv": argv, "cwd": str(cwd), "stdout": str(out), "stderr": str(err), "timeout": timeout,
                   "env": {"TMPDIR": str(cwd / "tmp")}}  # fmt: skip
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        reply = json.loads(self.proc.stdout.readline())
        texts = out.read_text(errors="replace"), err.read_text(errors="replace")
        out.unlink()
        err.unlink()
        return reply["rc"], texts[0], texts[1], reply["leftover"]

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def server():
    s = Server()
    yield s
    s.close()


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory, server) -> Path:
    folder = tmp_path_factory.mktemp("demo")
    (folder / "tmp").mkdir()
    rc, _, err, _ = server.run(["demo", "generate", "-c", "oscillated", "-o", "bad.npz", "-n", "231"], folder)
    assert rc == 0, err
    return folder / "bad.npz"


# --------------------------------------------------------------------------------------------- crafted files
def _arrays(demo: Path) -> dict[str, np.ndarray]:
    with np.load(demo, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _with_meta(demo: Path, path: Path, **changes) -> None:
    arrays = _arrays(demo)
    meta = json.loads(str(arrays["meta"][()]))
    meta.update(changes)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


def crafted_claimed_size(demo: Path, path: Path) -> None:
    """A valid file whose 'states' member's header claims a 10⁶ × 10⁶ array (8 TB) but holds a few bytes."""
    np.savez(path, **_arrays(demo))
    header = np.lib.format.header_data_from_array_1_0(np.zeros((1, 1), dtype=np.int64))
    header["shape"] = (10**6, 10**6)
    import io  # noqa: PLC0415

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    buf.write(b"\0" * 64)
    members = {}
    with zipfile.ZipFile(path) as zf:
        for name in zf.namelist():
            members[name] = zf.read(name)
    members["states.npy"] = buf.getvalue()
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def crafted_deep_meta(demo: Path, path: Path) -> None:
    arrays = _arrays(demo)
    meta = json.loads(str(arrays["meta"][()]))
    text = json.dumps(meta)[:-1] + ', "metadata": ' + "[" * 200_000 + "]" * 200_000 + "}"
    arrays["meta"] = np.array(text)
    np.savez(path, **arrays)


def crafted_truncated(demo: Path, path: Path) -> None:
    data = demo.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def crafted_pickle(demo: Path, path: Path) -> None:
    arrays = _arrays(demo)
    arrays["states"] = np.array([object()] * 3, dtype=object)
    np.savez(path, **arrays)


# --------------------------------------------------------------------------------------------- the table
@dataclass(frozen=True)
class Case:
    id: str
    argv: list[str]
    must: tuple[str, ...] = ()
    """Substrings the error line must contain (what was wrong), case-insensitive."""
    setup: Callable[[Path, Path], None] | None = None
    """``setup(sandbox, demo_file)`` builds the files the case needs (before the tree is snapshot)."""
    usage: bool = False
    """A usage error the parser (click) catches: its own ``Error:`` format."""
    warnings: int | None = None
    """If set, exactly this many ``warning:`` lines on stderr."""
    literal: tuple[str, ...] = ()
    """Substrings that must appear in stderr exactly as typed (markup not interpreted)."""
    tags: tuple[str, ...] = field(default=())


def _file(name: str, text: str = "x") -> Callable[[Path, Path], None]:
    return lambda box, demo: (box / name).write_text(text)


def _fifo(name: str) -> Callable[[Path, Path], None]:
    return lambda box, demo: os.mkfifo(box / name)


def _loop(name: str) -> Callable[[Path, Path], None]:
    return lambda box, demo: os.symlink(name, box / name)


def _dir(name: str) -> Callable[[Path, Path], None]:
    return lambda box, demo: (box / name).mkdir(parents=True)


def _crafted(fn, name: str = "evil.npz") -> Callable[[Path, Path], None]:
    return lambda box, demo: fn(demo, box / name)


def _copy_demo(name: str = "demo.npz") -> Callable[[Path, Path], None]:
    return lambda box, demo: (box / name).write_bytes(demo.read_bytes())


def _study_file(folder: str, name: str, text: str) -> Callable[[Path, Path], None]:
    def setup(box: Path, demo: Path) -> None:
        (box / folder).mkdir(parents=True, exist_ok=True)
        (box / folder / name).write_text(text)

    return setup


def _many(*setups) -> Callable[[Path, Path], None]:
    def setup(box: Path, demo: Path) -> None:
        for s in setups:
            s(box, demo)

    return setup


def _linear_policy(
    thetas: tuple[int, ...] | None = None, nan: bool = False, features: dict | None = None
) -> Callable[[Path, Path], None]:
    """A linear policy file (salrl-policy v2) as ``salrl train --env quadrotor-continuous`` writes it, then spoilt:
    ``thetas`` of another shape, a NaN bias, or another feature spec."""

    def setup(box: Path, demo: Path) -> None:
        from salrl.api import save_policy  # noqa: PLC0415
        from salrl.envs.quadrotor import QuadrotorConfig  # noqa: PLC0415
        from salrl.envs.quadrotor.continuous import CONTINUOUS_ENV_ID, ContinuousQuadrotorEngine  # noqa: PLC0415

        engine = ContinuousQuadrotorEngine()
        policy = engine.greedy_policy(np.zeros(engine.count_shape), np.random.default_rng(0))
        path = save_policy(box / "p.npz", policy, env_id=CONTINUOUS_ENV_ID, env_config=QuadrotorConfig().to_dict())
        arrays = _arrays(path)
        meta = json.loads(str(arrays["meta"][()]))
        if thetas is not None:
            arrays["thetas"] = np.zeros(thetas)
        if nan:
            arrays["biases"] = np.full(arrays["biases"].shape, np.nan)
        if features is not None:
            meta["features"] = features
        arrays["meta"] = np.array(json.dumps(meta))
        np.savez(path, **arrays)

    return setup


def _tiles_spec(**changes: object) -> dict:
    """The default tile coding's spec (:meth:`salrl.rl.continuous.TileCoding.spec`) with ``changes``."""
    spec = {"kind": "tiles", "z_range": [-3.0, 3.0], "v_range": [-0.5, 0.5], "n_z": 21, "n_v": 11,
            "offsets": [[0.0, 0.0]], "n_actions": 2}  # fmt: skip
    return spec | changes


T = ["train", "--method", "rl", "--out", "run", "--quiet"]
TC = [*T, "--env", "quadrotor-continuous"]
TS = ["train", "--method", "sal", "--out", "run", "--quiet"]
G = ["demo", "generate", "-c", "overdamped", "-n", "231"]

CASES: list[Case] = [
    # 1. text shown as typed, never as console markup
    Case("markup-set-value", [*R, "--set", "env.physics=[/x]"], ("env.physics",), literal=("[/x]",)),
    Case("markup-red-value", [*R, "--set", "env.physics=[red]bogus"], ("env.physics",), literal=("[red]bogus",)),
    Case(
        "markup-out-foreign",
        [*R, "--out", "res/[/x]"],
        ("not a salrl results folder",),
        foreign("res/[/x]"),
        literal=("res/[/x]",),
    ),  # fmt: skip
    Case("markup-demo-exists", [*G, "-o", "[red]x.npz"], ("exists",), _file("[red]x.npz"), literal=("[red]x.npz",)),
    Case("markup-unknown-key", [*R, "--set", "[bold]k=1"], ("unknown key",), literal=("[bold]k",)),
    Case("markup-train-demo", [*TS, "--demo", "[/x].npz"], ("no such file",), literal=("[/x].npz",)),
    # 2. values that must be refused before anything runs
    Case("overflow-diameter", [*R, "--set", "env.diameter_in=1e100"], ("diameter_in",)),
    Case("crash-reward-huge", [*R, "--set", "env.crash_reward=1e308"], ("crash_reward",)),
    Case("mass-zero", [*R, "--set", "env.mass_kg=0"], ("mass_kg",)),
    Case("mass-negative", [*R, "--set", "env.mass_kg=-1.2"], ("mass_kg",)),
    Case("mass-huge", [*R, "--set", "env.mass_kg=1e30"], ("mass_kg",)),
    Case("dt-nan", [*R, "--set", "env.dt_s=nan"], ("dt_s",)),
    Case("dt-zero", [*R, "--set", "env.dt_s=0"], ("dt_s",)),
    Case("gravity-huge", [*R, "--set", "env.gravity_m_s2=1e10"], ("gravity_m_s2",)),
    Case("tolerance-inf", [*R, "--set", "al.tolerance=inf"], ("tolerance",)),
    Case("tie-action-2", [*R, "--set", "demo.pd_tie_action=2"], ("pd_tie_action",)),
    Case("irl-rmax-inf", [*R, "--set", "corridor.irl.r_max=inf"], ("r_max",)),
    Case("irl-rmax-huge", [*R, "--set", "corridor.irl.r_max=1e300"], ("r_max",)),
    Case("irl-gamma-not-a-key", [*R, "--set", "corridor.irl.gamma=0.5"], ("corridor.irl.gamma", "unknown key")),
    Case("action-rpm-three", [*R, "--set", "env.action_rpm=1,2,3"], ("action_rpm",)),
    Case("action-rpm-outside", [*R, "--set", "env.action_rpm=100,5425"], ("rpm",)),
    Case("z-range-reversed", [*R, "--set", "env.z_range_m=3,-3"], ("z_range_m",)),
    Case("rpm-range-huge", [*R, "--set", "env.rpm_range=0,1e300"], ("rpm_range",)),
    Case("target-bin-outside", [*R, "--set", "env.target_z_bin=99"], ("target_z_bin",)),
    Case("epsilon-2", [*R, "--set", "qlearning.epsilon=2"], ("epsilon",)),
    Case("q-init-huge", [*R, "--set", "qlearning.q_init=1e300"], ("q_init",)),
    Case("no-hover-fixed-pair", [*R, "--set", "env.physics=fixed-pair", "--set", "env.mass_kg=0.01"], ("hover",)),
    Case("buffer-size-0", [*R, "--set", "sal.buffer_size=0"], ("buffer_size",)),
    Case("corridor-runs-0", [*R, "--set", "corridor.n_runs=0"], ("n_runs",)),
    Case("corridor-reward-huge", [*R, "--set", "corridor.env.reward_setting=1e300,1,1,1"], ("reward_setting",)),
    Case("baseline-phases", [*R, "--set", "baseline.phases=3"], ("baseline.phases",)),
    Case("set-no-equals", [*R, "--set", "env.mass_kg"], ("key=value",)),
    Case("set-group", [*R, "--set", "env=3"], ("group",)),
    Case("set-repeated", [*R, "--set", "gamma=0.5", "--set", "gamma=0.6"], ("more than once",)),
    Case("set-int-huge", [*R, "--set", "demo.trajectories=" + "9" * 30], ("out of range",)),
    Case("set-int-float", [*R, "--set", "demo.trajectories=1e9"], ("demo.trajectories", "integer")),
    Case("base-seed-negative", [*R, "--base-seed", "-1"], ("base-seed",)),
    Case("base-seed-huge", [*R, "--base-seed", str(2**70)], ("base-seed",)),
    Case("seeds-0", [*R, "--seeds", "0"], ("--seeds",)),
    Case("workers-0", ["reproduce", "--workers", "0"], ("--workers",)),
    Case("iterations-0", [*R, "--iterations", "0"], ("--iterations",)),
    Case("backend-bogus", [*R, "--backend", "mpi"], ("--backend",)),
    Case("scheduler-local", [*R, "--scheduler", "tcp://x:1"], ("--scheduler",)),
    Case("study-bogus", [*R, "thesis"], ("study",)),
    Case(
        "as-printed-one-warning", [*R, "--set", "env.physics=as-printed", "--max-steps", "1"], ("steps",), warnings=1
    ),  # fmt: skip
    # 3. sizes, refused with the estimate
    Case("seeds-1e9", [*R, "--seeds", "1000000000"], ("memory", "units")),
    Case("robustness-seeds-1e9", ["reproduce", "robustness", "--seeds", "1000000000"], ("robustness", "units")),
    Case("benchmark-seeds-1e9", ["reproduce", "benchmark", "--seeds", "1000000000"], ("benchmark", "steps")),
    Case("continuous-seeds-1e9", ["reproduce", "continuous", "--seeds", "1000000000"], ("continuous", "steps")),
    Case("n-z-bins-1e8", [*R, "--set", "env.n_z_bins=100000000"], ("memory",)),
    Case("n-blocks-1e5", [*R, "--set", "corridor.env.n_blocks=100000"], ("memory",)),
    Case("horizon-1e9", [*R, "--set", "env.horizon=1000000000"], ("memory",)),
    Case("demo-trajectories-1e9", [*R, "--set", "demo.trajectories=1000000000"], ("memory",)),
    Case("workers-1e6", ["reproduce", "--quiet", "--workers", "1000000", "--seeds", "1000"], ("memory",)),
    Case("max-memory-tiny", [*R, "--max-memory", "1K"], ("memory", "--max-memory")),
    Case("max-memory-bogus", [*R, "--max-memory", "lots"], ("--max-memory",)),
    Case("max-steps-tiny", [*R, "--max-steps", "10"], ("steps", "--max-steps")),
    Case("iterations-1e9", [*R, "--iterations", "1000000000"], ("steps",)),
    # 6. folders that are not ours
    Case("out-is-file", [*R, "--out", "f"], ("not a folder",), _file("f")),
    Case("out-under-file", [*R, "--out", "f/sub"], ("f/sub",), _file("f")),
    Case("out-foreign", [*R, "--out", "mine"], ("not a salrl results folder",), foreign("mine")),
    Case("out-foreign-force", [*R, "--out", "mine", "--force"], ("not a salrl results folder",), foreign("mine")),
    Case(
        "out-foreign-study",
        [*RQ, "--out", "res"],
        ("not a salrl run folder",),
        _study_file("res/quadrotor", "notes.txt", "mine"),
    ),  # fmt: skip
    Case("out-flat-layout", [*R, "--out", "res"], ("flat layout",), _study_file("res", "run-config.json", "{}")),
    Case(
        "out-flat-layout-with-index",
        [*R, "--out", "res"],
        ("flat layout",),
        _many(_study_file("res", "run-config.json", "{}"), _study_file("res", "report.md", "# old report\n")),
    ),
    # a user's file that merely bears a name salrl writes: the index alone, a study folder without run-config.json
    Case(
        "out-user-report",
        [*R, "--out", "notes"],
        ("not a salrl results folder",),
        _study_file("notes", "report.md", "# my notes\n"),
    ),
    Case(
        "out-study-user-report",
        [*RQ, "--out", "res"],
        ("not a salrl run folder",),
        _study_file("res/quadrotor", "report.md", "# my notes\n"),
    ),
    Case("out-symlink-loop", [*R, "--out", "loop"], ("symbolic links",), _loop("loop")),
    Case(
        "out-broken-link",
        [*R, "--out", "gone"],
        ("missing folder",),
        lambda box, demo: os.symlink("nowhere", box / "gone"),
    ),  # fmt: skip
    Case("train-out-loop", [*T, *TINY_TRAIN, "--out", "loop"], ("symbolic links",), _loop("loop")),
    Case(
        "run-config-list",
        [*RQ, "--out", "res"],
        ("run-config.json", "--force"),
        _study_file("res/quadrotor", "run-config.json", "[]"),
    ),  # fmt: skip
    Case(
        "run-config-deep",
        [*RQ, "--out", "res"],
        ("run-config.json", "--force"),
        _study_file("res/quadrotor", "run-config.json", "[" * 100_000 + "]" * 100_000),
    ),  # fmt: skip
    Case(
        "other-study-claims-list",
        [*RQ, "--out", "res"],
        ("corridor/claims.json", "salrl reproduce corridor"),
        _study_file("res/corridor", "claims.json", "[]"),
    ),  # fmt: skip
    Case(
        "other-study-claims-deep",
        [*RQ, "--out", "res"],
        ("corridor/claims.json", "damaged"),
        _study_file("res/corridor", "claims.json", "[" * 100_000 + "]" * 100_000),
    ),  # fmt: skip
    Case(
        "other-study-claims-fifo",
        [*RQ, "--out", "res"],
        ("corridor/claims.json",),
        _many(_dir("res/corridor"), _fifo("res/corridor/claims.json")),
    ),  # fmt: skip
    # train
    Case("train-seed-huge", [*T, "--seed", str(2**70)], ("--seed",)),
    Case("train-seed-negative", [*T, "--seed", "-1"], ("--seed",)),
    Case("train-method", ["train", "--method", "ppo", "--out", "run"], ("--method",)),
    Case("train-env", [*T, "--env", "cartpole"], ("--env",)),
    Case("train-no-demo", TS, ("--demo",)),
    Case("train-no-out", ["train", "--method", "rl"], ("--out",)),
    Case("train-demo-fifo", [*TS, "--demo", "pipe"], ("not a regular file",), _fifo("pipe")),
    Case("train-demo-loop", [*TS, "--demo", "loop"], ("symbolic links",), _loop("loop")),
    Case("train-demo-folder", [*TS, "--demo", "d"], ("folder",), _dir("d")),
    Case("train-demo-claimed", [*TS, "--demo", "evil.npz"], ("claims shape",), _crafted(crafted_claimed_size)),
    Case("train-demo-deep", [*TS, "--demo", "evil.npz"], ("nested",), _crafted(crafted_deep_meta)),
    Case("train-demo-truncated", [*TS, "--demo", "evil.npz"], ("truncated",), _crafted(crafted_truncated)),
    Case("train-demo-pickle", [*TS, "--demo", "evil.npz"], ("pickle",), _crafted(crafted_pickle)),
    Case("train-demo-text", [*TS, "--demo", "t.npz"], ("not a .npz",), _file("t.npz", "hello")),
    Case(
        "train-demo-env-config",
        [*TS, "--demo", "demo.npz", "--set", "env.physics=fixed-pair"],
        ("env config",),
        _copy_demo(),
    ),  # fmt: skip
    Case("train-out-foreign", [*T, *TINY_TRAIN], ("not a salrl train folder",), foreign("run")),
    Case("train-out-run", [*T, *TINY_TRAIN], ("already holds a run",), _study_file("run", "run.json", "{}")),
    Case("train-out-file", [*T, *TINY_TRAIN], ("not a folder",), _file("run")),
    Case("train-diameter", [*T, "--set", "env.diameter_in=1e100"], ("diameter_in",)),
    Case("train-iterations-negative", [*T, "--iterations", "-1"], ("--iterations",)),
    Case("train-max-memory", [*T, "--max-memory", "10"], ("memory",)),
    Case("train-trajectories-huge", [*T, "--set", "al.train_trajectories=1000000000000"], ("memory",)),
    Case("train-locked", [*T, *TINY_TRAIN], ("in use by another salrl run", "pid"), _dir("run"), tags=("locked",)),
    # demo generate
    Case("gen-trajectories-0", [*G[:-2], "-n", "0", "-o", "x.npz"], ("--trajectories",)),
    Case("gen-trajectories-1e9", [*G[:-2], "-n", "1000000000", "-o", "x.npz"], ("memory",)),
    Case("gen-seed-huge", [*G, "-o", "x.npz", "--seed", str(2**70)], ("--seed",)),
    Case("gen-controller", ["demo", "generate", "-c", "pid", "-o", "x.npz"], ("controller",)),
    Case("gen-exists", [*G, "-o", "x.npz"], ("exists", "--force"), _file("x.npz")),
    Case("gen-no-folder", [*G, "-o", "nowhere/x.npz"], ("does not exist",)),
    Case("gen-out-folder", [*G, "-o", "d"], ("folder",), _dir("d")),
    Case("gen-out-fifo-force", [*G, "-o", "p", "--force"], ("not a regular file",), _fifo("p")),
    Case("gen-diameter", [*G, "-o", "x.npz", "--set", "diameter_in=1e100"], ("diameter_in",)),
    Case("gen-n-z-bins", [*G, "-o", "x.npz", "--set", "n_z_bins=100000000"], ("memory",)),
    Case("gen-reading", [*G, "-o", "x.npz", "--reading", "sideways"], ("reading",)),
    Case("gen-tie-action", [*G, "-o", "x.npz", "--reading", "deviation", "--tie-action", "5"], ("tie",)),
    Case("gen-max-memory", [*G, "-o", "x.npz", "--max-memory", "-3G"], ("--max-memory",)),
    # demo info
    Case("info-fifo", ["demo", "info", "pipe"], ("not a regular file",), _fifo("pipe")),
    Case("info-loop", ["demo", "info", "loop"], ("symbolic links",), _loop("loop")),
    Case("info-folder", ["demo", "info", "d"], ("folder",), _dir("d")),
    Case("info-missing", ["demo", "info", "nothing.npz"], ("no such file",)),
    Case("info-claimed", ["demo", "info", "evil.npz"], ("claims shape",), _crafted(crafted_claimed_size)),
    Case("info-deep", ["demo", "info", "evil.npz"], ("nested",), _crafted(crafted_deep_meta)),
    Case("info-truncated", ["demo", "info", "evil.npz"], ("truncated",), _crafted(crafted_truncated)),
    Case("info-empty", ["demo", "info", "e.npz"], ("not a .npz",), _file("e.npz", "")),
    Case(
        "info-version",
        ["demo", "info", "v.npz"],
        ("newer",),
        lambda box, demo: _with_meta(demo, box / "v.npz", version=99),
    ),  # fmt: skip
    # train and demo generate on the continuous quadrotor
    Case("train-continuous-tilings-0", [*TC, "--set", "features.tilings=0"], ("features.tilings",)),
    Case("train-continuous-tile-grid", [*TC, "--set", "features.tile_grid=0,5"], ("features.tile_grid",)),
    Case(
        "train-continuous-rbf-nan",
        [*TC, "--set", "features.kind=rbf", "--set", "features.rbf_width=nan"],
        ("rbf_width",),
    ),  # fmt: skip
    Case("train-continuous-huge-grid", [*TC, "--set", "features.tile_grid=100000,100000"], ("memory",)),
    Case("train-continuous-pd-on", [*TC, "--set", "pd_on=cell"], ("pd_on",)),
    Case(
        "train-continuous-tabular-demo",
        [*TC, "--method", "al", "--demo", "demo.npz"],
        ("Quadrotor1DContinuous-v0",),
        _copy_demo(),
    ),  # fmt: skip
    Case("train-continuous-env-typo", [*T, "--env", "quadrotor-continous"], ("--env",)),
    Case("generate-pd-on-tabular", [*G, "-o", "x.npz", "--pd-on", "bin-centre"], ("--pd-on",)),
    Case("generate-env-unknown", [*G, "-o", "x.npz", "--env", "cartpole"], ("--env",)),
    # evaluate, animate, demo export / import
    Case("eval-linear-thetas", ["evaluate", "--policy", "p.npz"], ("thetas",), _linear_policy(thetas=(3, 5, 2))),
    Case("eval-linear-nan", ["evaluate", "--policy", "p.npz"], ("finite",), _linear_policy(nan=True)),
    Case(
        "eval-linear-spec",
        ["evaluate", "--policy", "p.npz"],
        ("feature spec",),
        _linear_policy(features={"kind": "tiles", "n_z": -1}),
    ),  # fmt: skip
    Case(
        "eval-linear-huge-claim",
        ["evaluate", "--policy", "p.npz"],
        ("more than a policy file may hold",),
        _linear_policy(features=_tiles_spec(n_z=31, n_v=31, offsets=[[0.0, 0.0]] * 1024)),
    ),  # fmt: skip
    Case(
        "eval-linear-bigint",
        ["evaluate", "--policy", "p.npz"],
        ("too large for a float",),
        _linear_policy(features=_tiles_spec(offsets=[[10**400, 0.0]])),
    ),  # fmt: skip
    Case("eval-fifo", ["evaluate", "--policy", "pipe"], ("not a regular file",), _fifo("pipe")),
    Case("eval-loop", ["evaluate", "--policy", "loop"], ("symbolic links",), _loop("loop")),
    Case("eval-folder", ["evaluate", "--policy", "d"], ("folder",), _dir("d")),
    Case("eval-text", ["evaluate", "--policy", "t.npz"], ("not a .npz",), _file("t.npz", "hello")),
    Case("eval-demo-file", ["evaluate", "--policy", "demo.npz"], ("salrl-policy",), _copy_demo()),
    Case("eval-no-policy", ["evaluate"], ("--policy",)),
    Case(
        "eval-measure",
        ["evaluate", "--policy", "p.npz", "--measure", "[red]x"],
        ("--measure",),
        _copy_demo("p.npz"),
        literal=("[red]x",),
    ),  # fmt: skip
    Case(
        "eval-rollouts-0",
        ["evaluate", "--policy", "p.npz", "--rollouts-per-start", "0"],
        ("--rollouts-per-start",),
        _copy_demo("p.npz"),
    ),  # fmt: skip
    Case("anim-fps-0", ["animate", "--out", "a.gif", "--method", "pd-good", "--fps", "0"], ("--fps",)),
    Case("anim-seed-huge", ["animate", "--out", "a.gif", "--method", "pd-good", "--seed", str(2**70)], ("seed",)),
    Case("anim-start", ["animate", "--out", "a.gif", "--method", "pd-good", "--start", "99,99"], ("--start",)),
    Case("anim-policy-fifo", ["animate", "--out", "a.gif", "--policy", "pipe"], ("not a regular file",), _fifo("pipe")),
    Case("anim-suffix", ["animate", "--out", "a.npz", "--method", "pd-good"], ("suffixes",)),
    Case("anim-exists", ["animate", "--out", "a.gif", "--method", "pd-good"], ("exists",), _file("a.gif")),
    Case(
        "anim-horizon-huge",
        ["animate", "--out", "a.gif", "--method", "pd-good", "--set", "horizon=1000000000"],
        ("memory",),
    ),  # fmt: skip
    Case(
        "export-fifo",
        ["demo", "export", "pipe", "--to", "imitation", "--out", "x.npz"],
        ("not a regular file",),
        _fifo("pipe"),
    ),  # fmt: skip
    Case("export-to", ["demo", "export", "demo.npz", "--to", "bogus"], ("--to",), _copy_demo()),
    Case(
        "export-exists",
        ["demo", "export", "demo.npz", "--to", "imitation", "--out", "t.npz"],
        ("exists",),
        _many(_copy_demo(), _file("t.npz")),
    ),  # fmt: skip
    Case(
        "import-fifo",
        ["demo", "import", "--from", "imitation", "pipe", "--env", "quadrotor", "--out", "y.npz"],
        ("not a regular file",),
        _fifo("pipe"),
    ),  # fmt: skip
    Case(
        "import-text",
        ["demo", "import", "--from", "imitation", "t.npz", "--env", "quadrotor", "--out", "y.npz"],
        ("not a .npz",),
        _file("t.npz", "hello"),
    ),  # fmt: skip
    Case(
        "import-loop",
        ["demo", "import", "--from", "imitation", "loop", "--env", "quadrotor", "--out", "y.npz"],
        ("symbolic links",),
        _loop("loop"),
    ),  # fmt: skip
    Case("import-from", ["demo", "import", "--from", "bogus", "--out", "y.npz"], ("--from",)),
    # bench
    Case("bench-repeats-0", ["bench", "--repeats", "0"], ("--repeats",)),
    Case("bench-repeats-huge", ["bench", "--repeats", "1000000000"], ("--repeats",)),
    Case(
        "bench-scaling-locked",
        ["bench", "--scaling", "--quick", "--out", "run"],
        ("in use by another salrl run", "pid"),
        _dir("run"),
        tags=("locked",),
    ),  # fmt: skip
    # usage errors: click's own format
    Case("usage-seeds-text", ["reproduce", "--seeds", "ten"], ("--seeds",), usage=True),
    Case("usage-train-option", ["train", "--bogus"], ("--bogus",), usage=True),
    Case("usage-generate-no-controller", ["demo", "generate", "-o", "x.npz"], ("--controller",), usage=True),
    Case("usage-command", ["reprodcue"], ("reprodcue",), usage=True),
    Case("usage-bench-repeats", ["bench", "--repeats", "x"], ("--repeats",), usage=True),
]


def _command(case: Case) -> str:
    return case.argv[0] if case.argv[0] != "demo" else " ".join(case.argv[:2])


def _tiered(cases: list[Case]) -> list:
    """The first case of each command in the fast tier, the rest marked slow (the full suite runs them all)."""
    seen: set[str] = set()
    out = []
    for case in cases:
        fast = _command(case) not in seen
        seen.add(_command(case))
        out.append(pytest.param(case, id=case.id, marks=() if fast else pytest.mark.slow))
    return out


@pytest.mark.parametrize("case", _tiered(CASES))
def test_hostile_input(case: Case, server: Server, demo_file: Path, tmp_path: Path):
    (tmp_path / "tmp").mkdir()
    if case.setup is not None:
        case.setup(tmp_path, demo_file)
    holder = None
    if "locked" in case.tags:  # another live run holds the folder's lock
        holder = os.open(tmp_path / "run" / ".salrl.lock", os.O_RDWR | os.O_CREAT)
        fcntl.flock(holder, fcntl.LOCK_EX)
        os.write(holder, f"pid {os.getpid()}: salrl train --out run\n".encode())
    before = snapshot(tmp_path)
    try:
        rc, out, err, leftover = server.run(case.argv, tmp_path, timeout=60)
    finally:
        if holder is not None:
            os.close(holder)
    after = snapshot(tmp_path)
    assert rc == 2, f"exit {rc}\nstdout: {out}\nstderr: {err}"
    assert "Traceback" not in out + err and "Exception ignored" not in out + err, err
    if case.usage:  # click's format as typer renders it: one boxed "Error" under the "Usage:" line
        errors = [line for line in err.splitlines() if "─ Error ─" in line or line.startswith("Error:")]
    else:
        errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, err
    if not case.usage:
        assert err.splitlines()[-1].startswith("error:"), err
        assert len(errors[0]) < 1000, errors[0]
    for text in case.must:
        assert text.lower() in err.lower(), f"{text!r} not in {err!r}"
    for text in case.literal:
        assert text in err, f"{text!r} not shown as typed in {err!r}"
    if case.warnings is not None:
        assert sum(line.startswith("warning:") for line in err.splitlines()) == case.warnings, err
    assert after == before, "files changed: " + ", ".join(
        sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    )
    assert not leftover, "a process of the command outlived it"


@pytest.mark.slow
def test_info_shows_metadata_as_typed(server: Server, demo_file: Path, tmp_path: Path):
    """File metadata that looks like console markup is printed as it is, not interpreted (nor crashing)."""
    (tmp_path / "tmp").mkdir()
    _with_meta(demo_file, tmp_path / "m.npz", metadata={"note": "[/x] and [red]bogus", "controller": "[bold]"})
    rc, out, err, _ = server.run(["demo", "info", "m.npz"], tmp_path)
    assert rc == 0, err
    assert "[/x] and [red]bogus" in out and "[bold]" in out and "Traceback" not in out + err


def test_the_table_is_large_and_covers_every_command():
    assert len(CASES) >= 60
    commands = {_command(c) for c in CASES}
    assert {"reproduce", "train", "demo generate", "demo info", "demo export", "demo import", "evaluate", "animate",
            "bench"} <= commands  # fmt: skip
