"""Observations through the FPS controller on the simulator, scenarios, replay, serve()."""

import socket

import pytest

import moons_fps as fps


def test_observation_in_virtual_time(small):
    t = fps.Targets.stare(small, density=20.0, seed=2)
    obs = fps.observe(t, seed=3)
    assert obs["fpus"] == 19 and obs["planned"] > 0
    assert obs["reached"] == obs["planned"]
    assert obs["contacts"] == 0 and obs["back_at_datum"] == 19
    assert obs["metrology"]["on_target"] == obs["metrology"]["measured"]
    assert obs["virtual_s"]["total"] > obs["wall_s"], "virtual time runs faster"


def test_injected_collision_raises_driver_error(small):
    t = fps.Targets.stare(small, density=20.0, seed=2)
    with pytest.raises(fps.DriverError) as e:
        fps.observe(t, seed=3, faults=["on 2+500 contact 0 1"])
    assert e.value.code == 601, "DE_NEW_COLLISION"
    assert {0, 1} <= set(e.value.fpus)
    assert "observation move" in str(e.value)


def test_bad_fault_script(small):
    t = fps.Targets.stare(small, density=20.0, seed=2)
    with pytest.raises(ValueError, match="faults"):
        fps.observe(t, faults=["at soon explode"])


def test_scenario_run_and_replay(tmp_path):
    from conftest import SCENARIOS

    rec = tmp_path / "collision.recording.json"
    out = fps.run_scenario(str(SCENARIOS / "collision-mid-move.toml"), record=str(rec))
    assert out["passed"] and out["result"] == "collision"
    assert fps.replay(str(rec)) > 0


def test_bad_scenario_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[grid]\nfpus = "seven"\n')
    with pytest.raises(fps.ScenarioError, match="bad.toml"):
        fps.run_scenario(str(bad))
    with pytest.raises(fps.ScenarioError, match="not a recording"):
        fps.replay(str(bad))


def test_serve_gateways_for_an_external_client(small, tmp_path):
    with fps.serve(small, port=0, seed=1) as server:
        assert server.running and len(server.addresses) >= 1
        st = fps.status(small, server.addresses, str(tmp_path / "db"))
        assert st["start"]["fpus"] == 19 and st["start"]["silent"] == []
        assert st["states"] == ["UNINITIALIZED"] * 19, "fresh firmware answered every FPU"
    assert not server.running
    host, port = server.addresses[0].rsplit(":", 1)
    with pytest.raises(OSError):
        socket.create_connection((host, int(port)), timeout=1).close()
