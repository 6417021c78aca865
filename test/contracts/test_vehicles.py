"""Vehicle files: layered over a scenario, every number sourced, the derived scenario checked against its rules.

Also the fail-safe parameters (``actuator.mode`` 'limited' unless declared, ``rotor_speed_min`` <
``rotor_speed_max``), the rotor numbering on the topic (``rotors.order``) and bad input refused with one
line naming the parameter before anything runs.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from quad_sim.cli import main
from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import (
    ActuatorParams,
    ModelParams,
    ObserverParams,
    RotorParams,
    auto_restart_period,
    default_config_path,
    disturbance_gains,
    load_scenario,
    merge_sections,
    node_parameters,
    read_params_file,
    read_params_files,
    vehicle_names,
    vehicle_path,
    write_params_file,
)

REPO = Path(__file__).resolve().parents[2]
PAPER = default_config_path()
REAL = ("crazyflie", "hummingbird", "x500")


def test_the_shipped_vehicles_are_there():
    assert vehicle_names() == ["crazyflie", "hummingbird", "paper", "x500"]


def test_the_paper_vehicle_is_todays_scenario():
    today = load_scenario(PAPER)
    layered = load_scenario([PAPER, vehicle_path("paper")])
    assert (layered.plant, layered.observer, layered.controller) == (today.plant, today.observer, today.controller)


@pytest.mark.parametrize("name", vehicle_names())
def test_every_number_of_a_vehicle_file_says_where_it_comes_from(name):
    """Each value line of the shared section carries a comment (its source, or the rule it follows)."""
    lines = vehicle_path(name).read_text().splitlines()
    start = lines.index("/**:")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("/")), len(lines))
    values = [ln for ln in lines[start:end] if re.match(r"^\s+\w+:\s*\S", ln) and not ln.strip().startswith("#")]
    assert values, name
    for line in values:
        key = line.split(":")[0].strip()
        previous = lines[lines.index(line) - 1].strip()
        assert "#" in line or previous.startswith("#"), f"{name}: {key} has no source comment"


@pytest.mark.parametrize("name", REAL)
def test_a_real_vehicle_flies_limited_rotors_from_the_commanded_start(name):
    s = load_scenario([PAPER, vehicle_path(name)])
    assert s.plant.actuator == s.controller.actuator and s.plant.actuator.mode == "limited"
    assert s.controller.command_filter.start == "command"
    assert s.plant.model == s.observer.model == s.controller.model
    assert s.plant.rotors == s.observer.rotors == s.controller.rotors
    assert s.controller.trajectory == load_scenario(PAPER).controller.trajectory  # the paper's helix


@pytest.mark.parametrize("name", REAL)
def test_the_derived_scenario_follows_the_rules(name):
    """restart_period 'auto' resolved by the rule; the written disturbance gains are the rule's (4 digits)."""
    s = load_scenario([PAPER, vehicle_path(name)])
    raw = read_params_files([PAPER, vehicle_path(name)])["/**/observer"]
    assert raw["gpebo.restart_period"] == "auto"
    assert s.observer.gpebo.restart_period == auto_restart_period(s.observer.model) > s.observer.gpebo.handover
    force, torque = disturbance_gains(s.plant.model, s.plant.actuator)
    assert s.plant.disturbance.force.gain == pytest.approx(force, rel=2e-4)
    assert s.plant.disturbance.torque.gain == pytest.approx(torque, rel=2e-4)
    paper = load_scenario(PAPER).plant.disturbance  # the paper's schedule: same times and pieces
    assert (s.plant.disturbance.force.starts, s.plant.disturbance.force.pieces) == (
        paper.force.starts, paper.force.pieces)
    assert (s.plant.disturbance.torque.starts, s.plant.disturbance.torque.pieces) == (
        paper.torque.starts, paper.torque.pieces)


def test_the_restart_rule_gives_the_documented_period_on_the_paper_vehicle():
    assert auto_restart_period(ModelParams()) == pytest.approx(60.0)
    assert auto_restart_period(ModelParams(k_t=0.0, k_c=0.0)) == 0.0  # no drag: Delta does not decay


def test_the_disturbance_rule_never_exceeds_the_paper_and_scales_a_weak_vehicle():
    assert disturbance_gains(ModelParams(), ActuatorParams(mode="signed")) == ((1.0,) * 3, (1.0,) * 3)
    strong = disturbance_gains(ModelParams(), ActuatorParams(mode="limited", rotor_speed_max=5000.0))
    assert strong[0] == (1.0,) * 3
    weak = disturbance_gains(ModelParams(), ActuatorParams(mode="limited", rotor_speed_max=800.0))
    assert 0.0 < weak[0][0] < 1.0  # less headroom than the paper's vehicle at 1000 rad/s: a smaller schedule
    # the paper's own vehicle with limited rotors: its force schedule is at the reference share (gain 1)
    assert disturbance_gains(ModelParams(), ActuatorParams(mode="limited"))[0][0] == pytest.approx(1.0)
    with pytest.raises(ConfigError, match="parameter 'actuator.rotor_speed_max': hover needs 665.9"):
        disturbance_gains(ModelParams(), ActuatorParams(mode="limited", rotor_speed_max=600.0))


def test_auto_restart_period_shorter_than_the_handover_is_refused():
    with pytest.raises(ConfigError, match=r"^parameter 'gpebo.restart_period': 'auto' gives 0.525 s"):
        ObserverParams(model=ModelParams(k_t=4.0), gpebo=ObserverParams().gpebo.__class__(restart_period="auto"))


# ----------------------------------------------------------------------------- fail safe

def test_rotors_are_limited_unless_signed_is_declared():
    assert ActuatorParams().mode == "limited"
    assert load_scenario(PAPER).plant.actuator.mode == "signed"  # the paper declares it


def test_a_scenario_without_actuator_mode_gets_limited_rotors(tmp_path):
    doc = yaml.safe_load(PAPER.read_text())
    del doc["/**"]["ros__parameters"]["actuator"]["mode"]
    path = tmp_path / "no_mode.yaml"
    path.write_text(yaml.safe_dump(doc))
    s = load_scenario(path)
    assert s.plant.actuator.mode == s.controller.actuator.mode == "limited"


@pytest.mark.parametrize("order", [(1, 2, 3, 3), (0, 1, 2, 3), (1, 2, 3), (1, 2, 3, 4, 5)])
def test_a_rotor_order_that_is_not_a_permutation_is_refused(order):
    with pytest.raises(ConfigError, match="permutation of 1, 2, 3, 4|in \\[1, 4\\]"):
        from quad_gpebo_control.params import build

        build(RotorParams, {"order": order})


# ----------------------------------------------------------------------------- layering

def test_a_later_file_wins_within_a_section_and_a_node_section_beats_a_shared_one(tmp_path):
    """The rcl rules (checked against rclpy, see docs/vehicles.md): sections merged by name in order of first
    appearance, a later value winning; for a node the matching sections apply in that order."""
    a = tmp_path / "a.yaml"
    b = tmp_path / "b.yaml"
    a.write_text("/**:\n  ros__parameters: {control_rate: 500.0, model: {mass: 1.0}}\n"
                 "/**/plant:\n  ros__parameters: {duration: 5.0}\n")
    b.write_text("/**/plant:\n  ros__parameters: {duration: 7.0}\n"
                 "/**:\n  ros__parameters: {model: {mass: 3.0}}\n")
    merged = merge_sections([read_params_file(a), read_params_file(b)])
    assert list(merged) == ["/**", "/**/plant"]
    plant = node_parameters(merged, "plant")
    assert plant["duration"] == 7.0 and plant["model.mass"] == 3.0 and plant["control_rate"] == 500.0
    one = write_params_file(merged, tmp_path / "one.yaml")  # what the launchers pass as one file
    assert read_params_file(one) == merged


def test_a_layered_file_is_validated_as_one(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters: {model: {mass: -0.5}}\n")
    with pytest.raises(ConfigError, match=r"^parameter 'model.mass': got -0.5"):
        load_scenario([PAPER, vehicle_path("hummingbird"), bad])


# ----------------------------------------------------------------------------- bad input, nothing started

def _vehicle_with(tmp_path, key: str, value) -> Path:
    """hummingbird.yaml with the line of ``key`` (its last dotted part) set to ``value``."""
    text, n = re.subn(rf"^(\s+{key.rsplit('.', 1)[-1]}:) [^#\n]*", rf"\g<1> {value} ",
                      vehicle_path("hummingbird").read_text(), count=1, flags=re.M)
    assert n == 1
    path = tmp_path / "vehicle.yaml"
    path.write_text(text)
    return path


BAD_VEHICLES = [  # key, value, the parameter the one error line names, text it contains
    ("model.mass", -0.5, "model.mass", "got -0.5"),
    ("rotors.order", [2, 4, 1, 1], "rotors.order", "a permutation of 1, 2, 3, 4"),
    ("actuator.rotor_speed_min", 1500.0, "actuator.rotor_speed_min", "rotor_speed_min < rotor_speed_max"),
    ("actuator.rotor_speed_min", 2000.0, "actuator.rotor_speed_min", "rotor_speed_min < rotor_speed_max"),
]


@pytest.mark.parametrize("command", ["experiment", "launch"])
@pytest.mark.parametrize("key, value, name, text", BAD_VEHICLES, ids=[f"{k}={v}" for k, v, _, _ in BAD_VEHICLES])
def test_a_bad_vehicle_file_is_one_line_and_nothing_starts(tmp_path, capsys, monkeypatch, command, key, value,
                                                          name, text):
    started = []
    monkeypatch.setattr("quad_sim.offline.experiment.simulate_loop", lambda *a, **k: started.append(a))
    monkeypatch.setattr("quad_sim.launch.commands.launch", lambda *a, **k: started.append(a))
    path = _vehicle_with(tmp_path, key, value)
    argv = (["experiment", "--no-figures", "--no-progress", "--config", str(PAPER), str(path)]
            if command == "experiment" else ["launch", str(PAPER), str(path), "--no-record"])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: parameter '{name}': ") and text in err[0], err
    assert not started


@pytest.mark.parametrize("command", [["experiment", "--no-figures"], ["sweep"], ["launch"]])
def test_an_unknown_vehicle_name_is_one_line(capsys, command):
    assert main([*command, "--vehicle", "blimp"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: parameter 'vehicle': unknown vehicle 'blimp'; allowed: "
                                               "crazyflie, hummingbird, paper, x500"), err


def test_the_vehicle_files_are_installed_with_the_package():
    setup = (REPO / "setup.py").read_text()
    assert 'glob("config/vehicles/*.yaml")' in setup


def test_experiment_vehicle_paper_is_the_paper_table(tmp_path):
    """``--vehicle paper`` prints today's table (the same ISE/IAE; the JSON of both runs compared)."""
    out = []
    for extra in ([], ["--vehicle", "paper"]):
        path = tmp_path / f"r{len(out)}.json"
        subprocess.run([sys.executable, "-m", "quad_sim.cli", "experiment", "--no-figures", "--no-progress",
                        "--duration", "3", "--json", str(path), *extra], check=True, capture_output=True, cwd=REPO)
        out.append(yaml.safe_load(path.read_text()))
    for scheme in ("nftsm", "eso", "gpebo"):
        assert out[0]["schemes"][scheme]["ISE"] == out[1]["schemes"][scheme]["ISE"]
        assert out[0]["schemes"][scheme]["IAE"] == out[1]["schemes"][scheme]["IAE"]


def test_a_rotor_speed_minimum_is_honoured_offline(tmp_path):
    """X500 with rotor_speed_min 600 rad/s (its ARGPEBO commands go down to ~526 in the first 2 s without it): the
    saturation-aware allocation keeps every commanded speed in [600, 1000] offline, as the nodes do."""
    floor = tmp_path / "floor.yaml"
    floor.write_text("/**:\n  ros__parameters: {actuator: {rotor_speed_min: 600.0}}\n")
    out = tmp_path / "r.json"
    assert main(["experiment", "--no-figures", "--no-progress", "--schemes", "gpebo", "--duration", "2", "--json",
                 str(out), "--config", str(PAPER), str(vehicle_path("x500")), str(floor)]) == 0
    m = yaml.safe_load(out.read_text())["schemes"]["gpebo"]
    assert m["diverged_at"] is None and m["within_limits_fraction"] == 1.0
    assert 600.0 <= m["rotor_speed_range"][0] and m["rotor_speed_range"][1] <= 1000.0


def test_sweep_vehicle_perturbs_the_vehicle_with_its_own_rotors():
    """``quad-gpebo sweep --vehicle`` layers the vehicle over the sweep's scenario; sweep.yaml's actuator list
    (the paper's ``signed``) gives way to the vehicle's limited rotors."""
    import argparse

    from quad_sim.montecarlo.commands import _spec_of, add_sweep_arguments

    parser = argparse.ArgumentParser()
    add_sweep_arguments(parser)
    plain = _spec_of(parser.parse_args([]))
    spec = _spec_of(parser.parse_args(["--vehicle", "hummingbird"]))
    assert plain.actuators == ("signed",) and spec.actuators == ("limited",)
    assert spec.scenario.plant.model.mass == 0.5 and spec.scenario_path.endswith("hummingbird.yaml")
    assert spec.runs == plain.runs and spec.uncertainty == plain.uncertainty


def test_quad_gpebo_vehicle_prints_what_the_rules_derive(capsys):
    assert main(["vehicle", "--vehicle", "x500"]) == 0
    out = capsys.readouterr().out
    assert "hover 769.17 rad/s" in out and "topic order [4, 3, 2, 1]" in out
    assert "disturbance gains by the rule: force 0.55, 0.55, 0.55, torque 1, 1, 0.6812" in out
    assert "restart_period auto: 8.736 s; the files give 8.736 s" in out
