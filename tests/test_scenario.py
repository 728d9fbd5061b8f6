# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Scenario validation of ``flexarm launch`` (pure: no process is started)."""

import pytest
import yaml
from flexarm_launch.node_params import SCENARIO_DIR, node_parameters, resolve_scenario
from flexarm_launch.scenario import ScenarioError, apply_set, load, validate


def test_shipped_scenarios_are_valid():
    names = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
    assert {"paper_collision", "paper_tracking"} <= set(names)
    for name in names:
        sc = load(resolve_scenario(name))
        assert sc.samples == round(sc["duration"] / sc["dt"])


def test_paper_collision_is_section_6_2():
    sc = load(resolve_scenario("paper_collision"))
    assert sc["collision"] == {"link": 1, "position": 0.15, "time": 1.0, "impulse": 0.5}
    assert sc["detector"]["method"] == "paper" and sc["detector"]["paper_threshold"] == 1e-7
    hard = load(resolve_scenario("hard_collision"))
    assert hard["collision"] == dict(sc["collision"], impulse=1.0)
    skip = ("name", "collision", "parameters")
    assert {k: v for k, v in hard.data.items() if k not in skip} == {
        k: v for k, v in sc.data.items() if k not in skip
    }
    # paper_collision is outside the model on purpose (its comments say so): the plant's range stop
    # is moved out of its way; hard_collision keeps the default and is stopped by it
    assert sc["parameters"]["plant"] == {"deflection_limit": 0.6}
    assert hard["parameters"]["plant"] == {}
    assert load(resolve_scenario("paper_tracking"))["collision"] is None


def test_set_overrides_any_key():
    sc = load(
        resolve_scenario("paper_collision"), ["collision.time=1.6", "trajectory.D=0.45", "mode=realtime"]
    )
    assert sc["collision"]["time"] == 1.6 and sc["trajectory"]["D"] == 0.45 and sc["mode"] == "realtime"
    sc = load(resolve_scenario("paper_tracking"), ["collision.link=2"])  # creates the mapping with defaults
    assert sc["collision"]["link"] == 2 and sc["collision"]["position"] == 0.15
    sc = load(resolve_scenario("paper_collision"), ["collision=null"])
    assert sc["collision"] is None


def test_switching_the_detector_never_inherits_the_other_threshold():
    from flexarm_launch.node_params import node_parameters

    sc = load(resolve_scenario("paper_tracking"), ["detector.method=nis"])
    ukf = node_parameters(sc, autostart=True, min_subscribers=1)["ukf"]
    assert ukf["detector"] == "nis" and "nis_threshold" not in ukf  # the chi-square quantile, not 1e-7
    assert ukf["paper_threshold"] == 1e-7
    # nis_collision names no paper threshold: the shipped calibration's (its parameter_files) stands,
    # not the nis one and not the scenario default
    cal = yaml.safe_load((SCENARIO_DIR.parent / "calibration" / "mismatch.yaml").read_text())
    cal = cal["/**/ukf"]["ros__parameters"]
    sc = load(resolve_scenario("nis_collision"), ["detector.method=paper"])
    ukf = node_parameters(sc, autostart=True, min_subscribers=1)["ukf"]
    assert ukf["detector"] == "paper" and ukf["paper_threshold"] == cal["paper_threshold"] != 1e-7
    # a threshold the user names wins over the parameter files
    sc = load(resolve_scenario("nis_collision"), ["detector.method=paper", "detector.paper_threshold=2e-6"])
    ukf = node_parameters(sc, autostart=True, min_subscribers=1)["ukf"]
    assert ukf["paper_threshold"] == 2e-6 and ukf["strain_nis_threshold"] == cal["strain_nis_threshold"]
    sc = load(resolve_scenario("nis_collision"), ["detector.strain_nis_threshold=40"])
    assert node_parameters(sc, autostart=True, min_subscribers=1)["ukf"]["strain_nis_threshold"] == 40.0
    sc = load(resolve_scenario("nis_collision"), ["dt=0.002", "duration=2.0", "collision.time=0.5"])
    params = node_parameters(sc, autostart=True, min_subscribers=1)
    assert (
        params["smc"]["dt"] == params["ukf"]["dt"] == params["plant"]["dt"] == 0.002
    )  # dt reaches all three


def test_set_reads_exponent_numbers_as_numbers():
    # YAML 1.1 (PyYAML) reads 1e-6 without a dot as a string; --set means the number
    sc = load(
        resolve_scenario("nis_collision"), ["parameters.ukf.strain_model_error=1e-6", "trajectory.D=5e-1"]
    )
    assert sc["parameters"]["ukf"]["strain_model_error"] == 1e-6 and sc["trajectory"]["D"] == 0.5
    sc = load(resolve_scenario("nis_collision"), ["parameters.ukf.process_noise_states=rates"])
    assert sc["parameters"]["ukf"]["process_noise_states"] == "rates"


@pytest.mark.parametrize(
    ("sets", "key"),
    [
        (["collision.link=3"], "collision.link"),
        (["collision.position=0.9"], "collision.position"),
        (["collision.position=-0.1"], "collision.position"),
        (["collision.time=-1"], "collision.time"),
        (["collision.time=7"], "collision.time"),
        (["collision.impulse=abc"], "collision.impulse"),
        (["duration=0"], "duration"),
        (["dt=fast"], "dt"),
        (["modes=0"], "modes"),
        (["mode=sometimes"], "mode"),
        (["detector.method=magic"], "detector.method"),
        (["detector.paper_threshold=-1"], "detector.paper_threshold"),
        (["detector.nis_threshold=0"], "detector.nis_threshold"),
        (["detector.threshold=1e-7"], "detector.threshold: replaced by"),
        (["trajectory.D=2.0"], "trajectory.D"),
        (["noise.process=3"], "noise.process"),
        (["colision.link=1"], "colision"),
        (["trajectory.speed=1"], "trajectory.speed"),
        (["parameters.planet.x=1"], "parameters.planet"),
        (["obstacle.x=0.1"], "obstacle.y"),  # the centre needs both coordinates
        (["obstacle.x=0.1", "obstacle.y=0.1", "obstacle.radius=-0.01"], "obstacle.radius"),
        (["obstacle.x=0.1", "obstacle.y=0.1", "obstacle.stiffness=0"], "obstacle.stiffness"),
        (["obstacle.x=0.1", "obstacle.y=0.1", "obstacle.height=1"], "obstacle.height"),
        (["obstacle.x=2.0", "obstacle.y=0.0"], "obstacle"),  # out of reach
        (["reaction=flee"], "reaction"),
    ],
)
def test_invalid_values_name_the_key(sets, key):
    with pytest.raises(ScenarioError) as err:
        load(resolve_scenario("paper_collision"), sets)
    assert str(err.value).startswith(key), str(err.value)
    # the key at fault is an attribute (no parsing of the text); the key is the deepest one named
    assert key.startswith(err.value.key) or err.value.key.startswith(key), (err.value.key, key)
    assert str(err.value) == f"{err.value.key}: {err.value.message}"


def test_bad_files_are_reported(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario"):
        load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: [1, 2\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load(bad)
    with pytest.raises(ScenarioError, match="expected key=value"):
        apply_set({}, "collision.time")


def test_node_parameters_carry_the_scenario():
    sc = validate({"collision": {"link": 2, "position": 0.2, "time": 0.5, "impulse": 0.05}, "modes": 3})
    p = node_parameters(sc, autostart=False, min_subscribers=2)
    assert p["plant"]["collision_link"] == 2 and p["plant"]["collision_time"] == 0.5
    assert p["plant"]["autostart"] is False and p["plant"]["min_subscribers"] == 2
    assert p["plant"]["modes"] == p["ukf"]["modes"] == p["smc"]["modes"] == 3
    none = node_parameters(validate({}), autostart=True, min_subscribers=1)
    assert none["plant"]["collision_link"] == 0


def test_obstacle_and_reaction_reach_the_nodes():
    sc = load(resolve_scenario("obstacle_link2"), ["reaction=retract"])
    p = node_parameters(sc, autostart=False, min_subscribers=1)
    ob = sc["obstacle"]
    assert (p["plant"]["obstacle_x"], p["plant"]["obstacle_y"], p["plant"]["obstacle_radius"]) == (
        ob["x"],
        ob["y"],
        ob["radius"],
    )
    assert p["plant"]["obstacle_stiffness"] == ob["stiffness"] > 0
    assert p["smc"]["reaction"] == "retract"
    none = node_parameters(load(resolve_scenario("paper_collision")), autostart=False, min_subscribers=1)
    assert none["plant"]["obstacle_radius"] == 0.0 and none["smc"]["reaction"] == "suspend"


TRUTH = ["truth.modes=6", "truth.perturb.youngs_modulus=0.05", "truth.perturb.tip_mass1=0.1"]


def test_truth_model_is_seeded_reproducible_and_only_the_plants():
    from flexarm_sim.core.params import load_params

    nominal = load_params()
    draws = []
    for seed in (0, 0, 1):
        sc = load(resolve_scenario("obstacle_link1"), [*TRUTH, f"seed={seed}"])
        p = node_parameters(sc, autostart=True, min_subscribers=1)
        assert p["plant"]["modes"] == 6 and p["ukf"]["modes"] == p["smc"]["modes"] == 2
        assert not any(k.startswith("arm.") for k in (*p["ukf"], *p["smc"]))
        e, m1 = p["plant"]["arm.youngs_modulus"], p["plant"]["arm.tip_mass1"]
        assert abs(e / nominal.youngs_modulus - 1) <= 0.05 and abs(m1 / nominal.tip_mass1 - 1) <= 0.1
        assert "arm.tip_mass2" not in p["plant"]  # only the keys named are perturbed
        draws.append((e, m1))
    assert draws[0] == draws[1]  # the same seed: the same plant
    assert draws[0] != draws[2]  # another seed: another plant
    # raw node parameters still win over the drawn ones
    sc = load(resolve_scenario("obstacle_link1"), [*TRUTH, "parameters.plant.modes=4"])
    assert node_parameters(sc, autostart=True, min_subscribers=1)["plant"]["modes"] == 4


@pytest.mark.parametrize(
    ("sets", "key"),
    [
        (["truth.modes=0"], "truth.modes"),
        (["truth.perturb.young=0.1"], "truth.perturb.young"),
        (["truth.perturb.dt=0.1"], "truth.perturb.dt"),
        (["truth.perturb.tip_mass1=1.5"], "truth.perturb.tip_mass1"),
        (["truth.perturb.tip_mass1=-0.1"], "truth.perturb.tip_mass1"),
        (["truth.colour=red"], "truth.colour"),
    ],
)
def test_bad_truth_names_the_key(sets, key):
    with pytest.raises(ScenarioError) as err:
        load(resolve_scenario("paper_collision"), sets)
    assert str(err.value).startswith(key), str(err.value)
    assert err.value.key == key
