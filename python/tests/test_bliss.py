"""The Python API against the Rust crates and the `sim` binary: worlds and their errors,
plans against known optima and the verifier's rules, episodes and batches against the
command line's results for the same seeds."""

import json
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import bliss

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "target" / "release" / "sim"


def untimed(o):
    """An outcome without its wall-clock measurements."""
    o = {k: v for k, v in o.items() if k not in ("compute_time", "physics")}
    o["plan_log"] = [{k: v for k, v in e.items() if k != "stats"} for e in o["plan_log"]]
    return o


def test_shipped_worlds_load_by_name_and_by_file():
    names = bliss.bundled_worlds()
    assert {"standard", "narrow", "entrapped", "random-01", "snowfield"} <= set(names)
    w = bliss.load_world("standard")
    assert (w.name, w.start, w.goal) == ("standard", (0.0, 0.0), (10.0, 10.0))
    assert w.obstacles[0][0] == "block" and len(w.obstacles[0][1]) == 4
    f = bliss.load_world(str(ROOT / "worlds" / "narrow.toml"))
    assert f.name == "narrow" and f.to_toml() == bliss.load_world("narrow").to_toml()
    assert math.isclose(w.with_risk(0.05).risk, 0.05)


def test_bad_worlds_raise_with_the_same_message_as_sim(tmp_path):
    bad = tmp_path / "concave.toml"
    bad.write_text(
        "name='c'\nstart=[0.0,0.0]\ngoal=[10.0,10.0]\nbounds={min=[-1.0,-1.0],max=[11.0,11.0]}\n"
        "[[obstacles]]\nname='l'\nvertices=[[3,3],[6,3],[6,6],[5,6],[5,4],[3,4]]\n"
    )
    with pytest.raises(bliss.WorldError) as e:
        bliss.load_world(str(bad))
    assert isinstance(e.value, bliss.BlissError)
    if SIM.exists():
        cli = subprocess.run([str(SIM), str(bad)], capture_output=True, text=True)
        assert cli.returncode == 1
        assert str(e.value) in cli.stderr
    with pytest.raises(bliss.WorldError, match="risk"):
        bliss.load_world("standard").with_risk(1.5)
    with pytest.raises(bliss.WorldError):
        bliss.load_world("no/such/world.toml")
    with pytest.raises(bliss.WorldError):
        bliss.world_from_toml("name = ")


def test_unknown_names_are_value_errors():
    w = bliss.load_world("standard")
    with pytest.raises(ValueError, match="unknown planner"):
        bliss.plan(w, planner="rrt")
    with pytest.raises(ValueError, match="unknown plant"):
        bliss.run_episode(w, plant="wheel")
    with pytest.raises(bliss.RobotError, match="nope.toml"):
        bliss.run_episode(w, plant="full-body", robot="nope.toml")


def test_the_milp_plan_is_the_known_optimum_and_keeps_the_rules():
    w = bliss.load_world("standard")
    r = bliss.plan(w)
    assert r["status"] == "optimal" and r["gap"] is None
    cfg = json.loads(w._planner_json())
    # standard's optimum (README, Table II / sim bench): 115.5 s, one scan.
    assert r["objective"] == pytest.approx(115.5) and r["scans"] == 1
    assert r["execution_time"] == pytest.approx(r["moves"] * cfg["step_time"] + r["scans"] * cfg["scan_time"])
    p = w.start
    for s in r["steps"]:
        if s["kind"] == "move":
            step = math.dist(p, s["to"])
            assert step <= cfg["max_speed"] * cfg["step_time"] + 1e-6
            p = tuple(s["to"])
    assert abs(p[0] - w.goal[0]) + abs(p[1] - w.goal[1]) <= cfg["goal_tolerance"] + 1e-6
    # The baselines are slower than the MILP's optimum, never faster.
    for planner in ("two-stage", "pomdp"):
        b = bliss.plan(w, planner=planner)
        assert b["steps"] is not None and b["objective"] >= r["objective"] - 1e-9, planner
    # The robot's settings plan the slower snake (cruise 0.25 m/s): a longer plan.
    assert bliss.plan(w, robot_planner=True)["objective"] > r["objective"]


def test_an_episode_matches_sim_for_the_same_seed():
    w = bliss.load_world("narrow")
    o = bliss.run_episode(w, seed=7, trace=True)
    assert o["end"]["end"] == "reached" and o["seed"] == 7
    # Every planning call's plan is sent but the last, empty one (already in the goal set).
    sent = [e for e in o["plan_log"] if e["moves"] + e["scans"] > 0]
    assert len(o["trace"]) > 1 and len(o["sent_plans"]) == len(sent) >= 2
    assert untimed(o) == untimed(bliss.run_episode(w, seed=7, trace=True)), "deterministic"
    if SIM.exists():
        cli = subprocess.run(
            [str(SIM), "narrow", "--plant", "point-mass", "--replay", "7", "--json", "-"],
            capture_output=True,
            text=True,
            check=True,
        )
        run = json.loads(cli.stdout)["batches"][0]["runs"][0]
        for k in ("execution_time", "scans", "moves", "max_drift", "min_clearance"):
            assert run[k] == o[k], k


def test_evaluate_reproduces_the_command_lines_table_and_frames(tmp_path):
    res = bliss.evaluate(["standard"], planners=["milp", "two-stage"], runs=4, seed=1, threads=2)
    assert [s["planner"] for s in res["summaries"]] == ["milp", "two-stage"]
    assert len(res["runs"]) == 8 and {r["planner"] for r in res["runs"]} == {"milp", "two-stage"}
    one_thread = bliss.evaluate(["standard"], planners=["milp", "two-stage"], runs=4, seed=1, threads=1)
    assert [untimed(r) for r in one_thread["runs"]] == [untimed(r) for r in res["runs"]], "whatever the threads"
    if SIM.exists():
        out = tmp_path / "b.json"
        subprocess.run(
            [str(SIM), "standard", "--plant", "point-mass", "--planner", "milp,two-stage", "--runs", "4",
             "--seed", "1", "--json", str(out)],
            capture_output=True,
            check=True,
        )
        cli = json.loads(out.read_text())
        for py_s, cli_s in zip(res["summaries"], cli["summaries"]):
            for k in ("success_rate", "collided_runs", "execution_time", "scans", "max_drift"):
                assert py_s[k] == cli_s[k], k
    pd = pytest.importorskip("pandas")
    df = bliss.to_dataframe(res)
    assert len(df) == 8 and {"world", "planner", "execution_time", "end.end"} <= set(df.columns)
    assert df.groupby("planner")["scans"].mean()["two-stage"] >= df.groupby("planner")["scans"].mean()["milp"]
    s = bliss.to_dataframe(res["summaries"])
    assert "collision_rate.upper" in s.columns


def test_full_body_episodes_and_batches_run_from_python():
    o = bliss.run_episode("standard", plant="full-body", seed=3)
    assert o["end"]["end"] == "reached" and o["physics"]["steps"] > 1000
    assert o["plan_log"][0]["refine"]["status"] == "refined", "refined for the body by default"
    off = bliss.run_episode("standard", plant="full-body", seed=3, refine="off")
    assert "refine" not in off["plan_log"][0] and off["min_clearance"] < o["min_clearance"]
    res = bliss.evaluate("standard", plant="full-body", runs=2, seed=1)
    assert res["summaries"][0]["plant"] == "full-body" and len(res["runs"]) == 2


def test_long_work_releases_the_gil():
    # While full-body episodes run in a thread, the main thread keeps running Python.
    done = threading.Event()
    ticks = []

    def work():
        bliss.evaluate("standard", plant="full-body", runs=4, seed=2, threads=1)
        done.set()

    t = threading.Thread(target=work)
    started = time.perf_counter()
    t.start()
    while not done.is_set():
        ticks.append(time.perf_counter())
        time.sleep(0.005)
    t.join()
    elapsed = time.perf_counter() - started
    assert elapsed > 0.3, "the work is long enough to tell"
    assert len(ticks) > 0.3 * elapsed / 0.005, f"the main thread ran {len(ticks)} times in {elapsed:.2f} s"


def test_the_example_reproduces_the_readme_table_two_row():
    out = subprocess.run(
        [sys.executable, str(ROOT / "python" / "examples" / "table2_row.py")],
        capture_output=True, text=True, check=True,
    ).stdout
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("### Table II reproduced"):]
    for planner in ("milp", "two-stage"):
        row = next(l for l in table.splitlines() if l.startswith("standard") and f" {planner} " in l).split()
        # world planner plant Δc runs SR coll fail ET ± sd CT ± sd scans ± sd …
        sr, et, et_sd, scans = row[5], row[8], row[10], row[14]
        mine = next(l for l in out.splitlines() if l.startswith("standard") and f" {planner} " in l).split()
        assert (mine[2], mine[3], mine[5], mine[9]) == (sr, et, et_sd, scans), (planner, mine, row)
