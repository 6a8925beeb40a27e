"""Fault campaigns on a Dask LocalCluster (``moons_fps.campaign``).

The real ``fps`` binary: ``$MOONS_FPS_BIN`` if set, else the workspace's newer of
``target/release/fps`` and ``target/debug/fps`` (``.ci/run`` runs ``cargo test
--workspace`` before this suite, which builds ``target/debug/fps``, the binary
``.ci/campaign-test.sh`` uses too), else it is built (``cargo build --release -p
harness``). Shrinking, and a task that fails, are tested on a stand-in ``fps`` (a script
written below that answers ``fps campaign`` with made-up runs, some failing) so that no
real failing seed is needed.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pandas")

from moons_fps import campaign  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SMALL = dict(max_fpus=19, max_faults=2, shrink_budget=5)


def _real_fps() -> str:
    env = os.environ.get("MOONS_FPS_BIN")
    if env:
        return env
    built = [p for p in (REPO / "target" / "release" / "fps", REPO / "target" / "debug" / "fps")
             if p.is_file()]
    if built:
        return str(max(built, key=lambda p: p.stat().st_mtime))
    if shutil.which("cargo") is None:
        pytest.skip("no fps binary in target/ and no cargo to build one; set MOONS_FPS_BIN")
    subprocess.run(["cargo", "build", "--release", "-p", "harness", "--bin", "fps"],
                   cwd=REPO, check=True, timeout=3600)
    return str(REPO / "target" / "release" / "fps")


@pytest.fixture(scope="module")
def fps_bin() -> str:
    return _real_fps()


def _stable(runs: list[dict]) -> list[dict]:
    """A run's result but its wall time (the only field that depends on the machine)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in runs]


def _cli(fps: str, tmp: Path, seed: int, runs: int, **o) -> tuple[dict, str]:
    out = tmp / "direct.json"
    args = [fps, "campaign", "--seed", str(seed), "--runs", str(runs), "--jobs", "1",
            "--quiet", "--json", str(out), "--out", str(tmp / "direct-failures")]
    for k, v in o.items():
        args += ["--" + k.replace("_", "-"), str(v)]
    p = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert p.returncode in (0, 1) and out.is_file(), p.stderr
    return json.loads(out.read_text()), p.stdout


def test_a_short_campaign_on_two_workers_is_the_cli_s_and_one_worker_s(tmp_path, fps_bin):
    direct, printed = _cli(fps_bin, tmp_path, 1, 8, **SMALL)
    c = campaign.run(8, seed=1, workers=2, chunk=3, fps=fps_bin, out=tmp_path / "failures",
                     json=tmp_path / "merged.json", **SMALL)
    merged = json.loads((tmp_path / "merged.json").read_text())
    assert merged == c.json
    assert set(merged) == set(direct) == {"runs", "shrunk", "wall_s", "jobs"}
    assert [r["seed"] for r in merged["runs"]] == list(range(1, 9))
    assert _stable(merged["runs"]) == _stable(direct["runs"]), "the CLI's runs, per run"
    assert merged["shrunk"] == direct["shrunk"]
    assert merged["jobs"] == 2 and c.workers == 2

    # The summary is the CLI's, line for line; the first names the workers.
    table = printed[printed.index("8 runs in"):]
    assert str(c).splitlines()[1:] == table.splitlines()[1:]
    assert " on 2 Dask workers: " in str(c).splitlines()[0]
    assert "runs/s" in str(c).splitlines()[0]

    df = c.runs
    assert df["seed"].tolist() == list(range(1, 9))
    assert df["fpus"].between(7, 19).all()
    assert {"result", "faults", "operations", "failed", "kinds", "virtual_s"} <= set(df.columns)
    assert df["failed"].sum() == len(c.summary["failing_seeds"])
    s = c.summary
    assert s["runs"] == 8 and s["workers"] == 2 and s["runs_per_s"] > 0
    assert sum(s["results"].values()) == 8 and set(s["invariant_failures"]) == set(
        campaign.summary.KINDS)
    assert sorted({seed for seed, _, _ in c.failures}) == s["failing_seeds"]

    one = campaign.run(8, seed=1, workers=1, fps=fps_bin, out=tmp_path / "failures-1",
                       **SMALL)
    assert one.workers == 1 and one.json["jobs"] == 1
    assert _stable(one.json["runs"]) == _stable(merged["runs"]), "1 worker or 2: the same"
    assert one.json["shrunk"] == merged["shrunk"]


# --- a stand-in fps: made-up runs, seeds divisible by 5 fail no-way-forward and by 7
# lost-track; shrinking as the CLI's rule (the first failing run of each kind); the
# option --max-faults 13 makes the chunk holding seed 13 fail without its JSON.
FAKE = '''\
import argparse, json, sys
from pathlib import Path
if sys.argv[1:] == ["--version"]:
    print("fps 0.0.0-stand-in"); sys.exit(0)
p = argparse.ArgumentParser()
p.add_argument("command")
for o in ("--seed", "--runs", "--jobs", "--min-fpus", "--max-fpus", "--max-faults",
          "--max-steps", "--shrink-budget"):
    p.add_argument(o, type=int)
p.add_argument("--json"); p.add_argument("--out"); p.add_argument("--quiet", action="store_true")
a = p.parse_args()
seeds = range(a.seed, a.seed + a.runs)
if a.max_faults == 13 and 13 in seeds:
    print("fps: the stand-in fails on seed 13", file=sys.stderr); sys.exit(1)
def violations(s):
    v = []
    if s % 5 == 0: v.append({"kind": "no-way-forward", "detail": f"seed {s}: stuck — no way"})
    if s % 7 == 0: v.append({"kind": "lost-track", "detail": f"seed {s}: 1.5° off"})
    return v
runs = [{"seed": s, "fpus": 7 + s % 13, "faults": ["contact"] * (s % 2) + ["crash"] * (s % 3 == 0),
         "operations": ["datum"] * (s % 3), "result": "timeout" if s % 4 == 0 else "ok",
         "violations": violations(s), "virtual_s": s * 1.5, "wall_s": 0.01} for s in seeds]
order = ["lost-track", "no-way-forward"]
shrunk, done = [], set()
if a.shrink_budget:
    for r in runs:
        for k in sorted({v["kind"] for v in r["violations"]}, key=order.index):
            if k in done: continue
            done.add(k)
            Path(a.out).mkdir(parents=True, exist_ok=True)
            f = Path(a.out) / f"campaign-{r['seed']}-{k}.toml"
            f.write_text(f'name = "campaign seed {r["seed"]}: {k}"\\n# budget {a.shrink_budget}\\n')
            shrunk.append({"seed": r["seed"], "kind": k, "tried": min(a.shrink_budget, 3),
                           "file": str(f), "fpus": 7, "faults": 1})
Path(a.json).write_text(json.dumps({"runs": runs, "shrunk": shrunk, "wall_s": 0.5, "jobs": 1}))
bad = sum(1 for r in runs if r["violations"])
if bad:
    print(f"fps: {bad} of {len(runs)} runs broke an invariant", file=sys.stderr); sys.exit(1)
'''


@pytest.fixture(scope="module")
def fake_fps(tmp_path_factory) -> str:
    p = tmp_path_factory.mktemp("stand-in") / "fps"
    p.write_text(f"#!{sys.executable}\n" + FAKE)
    p.chmod(p.stat().st_mode | stat.S_IXUSR)
    return str(p)


@pytest.fixture(scope="module")
def scheduler():
    """A running LocalCluster, reached by its address (as a remote one would be)."""
    import warnings

    from distributed import LocalCluster

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port 8787 is already in use")
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    with cluster:
        yield cluster.scheduler_address


def test_failures_are_shrunk_as_the_cli_shrinks_them_and_written_on_the_client(
        tmp_path, fake_fps, scheduler):
    direct, _ = _cli(fake_fps, tmp_path, 1, 40, shrink_budget=9)
    heard = []
    c = campaign.run(40, seed=1, scheduler=scheduler, chunk=3, fps=fake_fps,
                     out=tmp_path / "failures", shrink_budget=9,
                     progress=lambda done, of, r: heard.append((done, of, r["seed"])))
    assert _stable(c.json["runs"]) == _stable(direct["runs"])
    # The first failing run of each kind over the whole campaign (seeds 5 and 7), not the
    # first of each chunk; the files written into out on the client.
    assert [(s["seed"], s["kind"]) for s in c.json["shrunk"]] == [
        (5, "no-way-forward"), (7, "lost-track")]
    for mine, cli in zip(c.json["shrunk"], direct["shrunk"]):
        assert list(mine) == list(cli)
        assert {k: v for k, v in mine.items() if k != "file"} == \
            {k: v for k, v in cli.items() if k != "file"}
        assert Path(mine["file"]).parent == tmp_path / "failures"
        assert Path(mine["file"]).read_text() == Path(cli["file"]).read_text()
    assert sorted(p.name for p in (tmp_path / "failures").iterdir()) == [
        "campaign-5-no-way-forward.toml", "campaign-7-lost-track.toml"]
    failures = c.failures
    assert (5, "no-way-forward", tmp_path / "failures" / "campaign-5-no-way-forward.toml") \
        in failures
    assert (35, "lost-track", None) in failures and (35, "no-way-forward", None) in failures
    assert [f[0] for f in failures] == sorted(f[0] for f in failures)
    assert c.summary["failing_seeds"] == [5, 7, 10, 14, 15, 20, 21, 25, 28, 30, 35, 40]
    assert c.summary["invariant_failures"]["no-way-forward"] == 8
    assert c.summary["invariant_failures"]["lost-track"] == 5
    assert not c.ok
    text = str(c)
    assert "12 runs failed; seeds 5, 7, 10, 14, 15, 20, 21, 25, 28, 30, 35, 40 " in text
    assert f"shrunk seed 5 (no-way-forward): 7 FPUs, 1 faults after 3 runs → " \
           f"{tmp_path / 'failures' / 'campaign-5-no-way-forward.toml'}" in text
    assert sorted(s for _, _, s in heard) == list(range(1, 41))
    assert [d for d, _, _ in heard] == list(range(1, 41)) and {of for _, of, _ in heard} == {40}
    assert c.workers == 2

    # One chunk, or no shrinking: the same runs; no shrinking writes nothing.
    whole = campaign.run(40, seed=1, scheduler=scheduler, chunk=40, fps=fake_fps,
                         out=tmp_path / "whole", shrink_budget=9)
    assert whole.json["runs"] == c.json["runs"] and \
        [(s["seed"], s["kind"]) for s in whole.json["shrunk"]] == [
            (5, "no-way-forward"), (7, "lost-track")]
    none = campaign.run(40, seed=1, scheduler=scheduler, fps=fake_fps,
                        out=tmp_path / "none", shrink_budget=0)
    assert none.json["shrunk"] == [] and list((tmp_path / "none").iterdir()) == []
    assert all(p is None for _, _, p in none.failures)


def test_a_task_that_fails_names_its_seeds(tmp_path, fake_fps, scheduler):
    with pytest.raises(campaign.CampaignError, match=r"--seed 13 --runs 1 .*seed 13"):
        campaign.run(20, seed=1, scheduler=scheduler, chunk=1, fps=fake_fps,
                     out=tmp_path, max_faults=13)


def test_command_line(tmp_path, fake_fps, scheduler):
    r = subprocess.run(
        [sys.executable, "-m", "moons_fps.campaign", "--runs", "12", "--seed", "1",
         "--scheduler", scheduler, "--fps", fake_fps, "--out", str(tmp_path / "f"),
         "--json", str(tmp_path / "c.json"), "--quiet", "--max-fpus", "19",
         "--shrink-budget", "4"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 1, r.stderr
    assert "3 of 12 runs broke an invariant" in r.stderr
    assert "seed 5: 12 FPUs" in r.stdout and "INVARIANT FAILED: no-way-forward: seed 5" in r.stdout
    assert "seed 4:" not in r.stdout, "--quiet: only the failing runs' lines"
    assert "12 runs in " in r.stdout and " on 2 Dask workers: " in r.stdout
    assert "3 runs failed; seeds 5, 7, 10 " in r.stdout
    merged = json.loads((tmp_path / "c.json").read_text())
    assert len(merged["runs"]) == 12 and len(merged["shrunk"]) == 2
    assert (tmp_path / "f" / "campaign-7-lost-track.toml").is_file()

    bad = subprocess.run([sys.executable, "-m", "moons_fps.campaign", "--runs", "0",
                          "--fps", fake_fps], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "runs=0" in bad.stderr


# --- bad input: refused before any cluster starts, each error naming what.

def test_bad_runs_seeds_and_options(fake_fps):
    for runs in (0, -3):
        with pytest.raises(ValueError, match=f"runs={runs}: at least 1 run"):
            campaign.run(runs, fps=fake_fps)
    with pytest.raises(TypeError, match="runs: a whole number"):
        campaign.run("8", fps=fake_fps)
    with pytest.raises(ValueError, match="last run's seed would pass"):
        campaign.run(2, seed=2**64 - 1, fps=fake_fps)
    with pytest.raises(ValueError, match=r"--max-fpus 5 is outside 7..=1062"):
        campaign.run(8, fps=fake_fps, max_fpus=5)
    with pytest.raises(ValueError, match="--min-fpus 100 is more than --max-fpus 50"):
        campaign.run(8, fps=fake_fps, min_fpus=100, max_fpus=50)
    with pytest.raises(TypeError, match="unknown fps campaign option 'max_fpu'"):
        campaign.run(8, fps=fake_fps, max_fpu=19)
    with pytest.raises(TypeError, match="jobs: set by the campaign.*workers="):
        campaign.run(8, fps=fake_fps, jobs=2)
    with pytest.raises(ValueError, match="workers=0"):
        campaign.run(8, fps=fake_fps, workers=0)
    with pytest.raises(ValueError, match="chunk=0"):
        campaign.run(8, fps=fake_fps, chunk=0)


def test_bad_out_and_json(tmp_path, fake_fps):
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    with pytest.raises(OSError, match="out=.*a-file.*cannot write into the folder"):
        campaign.run(8, fps=fake_fps, out=a_file)
    with pytest.raises(IsADirectoryError, match="json=.*is a folder"):
        campaign.run(8, fps=fake_fps, out=tmp_path / "o", json=tmp_path)
    with pytest.raises(FileNotFoundError, match="json=.*does not exist"):
        campaign.run(8, fps=fake_fps, out=tmp_path / "o", json=tmp_path / "no" / "c.json")


def test_the_binary_is_found_or_every_place_tried_is_named(tmp_path, monkeypatch, fake_fps):
    with pytest.raises(FileNotFoundError, match="fps='/nonexistent/fps': not an executable"):
        campaign.run(8, fps="/nonexistent/fps")
    monkeypatch.setenv("MOONS_FPS_BIN", "/nonexistent/fps")
    with pytest.raises(FileNotFoundError, match="MOONS_FPS_BIN=/nonexistent/fps"):
        campaign.run(8)
    monkeypatch.setenv("MOONS_FPS_BIN", fake_fps)
    assert campaign.find_fps() == str(Path(fake_fps).resolve())

    # Nothing given, nothing on PATH, the workspace's binary not built: all three named.
    monkeypatch.delenv("MOONS_FPS_BIN")
    monkeypatch.setenv("PATH", str(tmp_path))
    release = tmp_path / "target" / "release" / "fps"
    monkeypatch.setattr(campaign, "_workspace_binary", lambda: release)
    with pytest.raises(FileNotFoundError) as e:
        campaign.run(8)
    for tried in ("the fps argument (not given)", "MOONS_FPS_BIN (not set)",
                  "fps on PATH (none)", f"{release} (not built"):
        assert tried in str(e.value)
    # The workspace's build when there is one, PATH before it.
    release.parent.mkdir(parents=True)
    shutil.copy(fake_fps, release)
    assert campaign.find_fps() == str(release)
    on_path = tmp_path / "bin"
    on_path.mkdir()
    shutil.copy(fake_fps, on_path / "fps")
    monkeypatch.setenv("PATH", str(on_path))
    assert campaign.find_fps() == str(on_path / "fps")


def test_the_workspace_binary_is_looked_for_above_the_package():
    ws = campaign._workspace_binary()
    # (Installed into target/python-venv or run from python/: the workspace is above.)
    if ws is not None:
        assert ws.parts[-3:] == ("target", "release", "fps")
        assert (ws.parents[2] / "Cargo.toml").is_file()


def test_an_unreachable_scheduler_is_named(fake_fps):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    with pytest.raises(ConnectionError, match=f"scheduler='{address}': no Dask scheduler"):
        campaign.run(8, scheduler=address, fps=fake_fps, connect_timeout=2)


def test_the_summary_of_a_cli_json_is_the_cli_s(tmp_path, fps_bin):
    """Any ``fps campaign --json`` file read back gives the CLI's table (its threads in
    the first line too)."""
    data, printed = _cli(fps_bin, tmp_path, 20, 3, max_fpus=7, max_faults=1,
                         shrink_budget=0)
    assert campaign.summary.text(data) == printed[printed.index("3 runs in"):]
