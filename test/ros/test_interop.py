"""Another stack's view: a plain rclpy process (test/helpers/foreign_client.py, which imports nothing of
ours) on the user's ROS_DOMAIN_ID sees a launched run, decodes the same values as the bag holds, and its
NaN poses leave every command finite. Also the ROS_DOMAIN_ID convention of the launcher."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from quad_gpebo_control.bag.reader import read_messages
from quad_gpebo_control.errors import ConfigError
from quad_sim.launch import environment_domain, launch

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"
CLIENT = Path(__file__).resolve().parents[1] / "helpers" / "foreign_client.py"


def test_domain_follows_the_ros_convention():
    assert environment_domain({}) is None  # (launch then leases a domain: ros.domains)
    assert environment_domain({"ROS_DOMAIN_ID": ""}) is None
    assert environment_domain({"ROS_DOMAIN_ID": "42"}) == 42
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID"):
        environment_domain({"ROS_DOMAIN_ID": "forty-two"})


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _bag_values(bag: Path) -> dict:
    out: dict = {"pose": {}, "odometry": {}, "disturbance": {}, "rotor_speeds": {}}
    for m in read_messages(bag, ["/quad/pose", "/quad/estimate/odometry", "/quad/estimate/disturbance",
                                 "/quad/rotor_speeds"]):
        msg = m.msg
        if m.topic.endswith("/pose"):
            p, o = msg.pose.position, msg.pose.orientation
            if math.isfinite(p.x):  # the client's injected NaN poses are on the topic too
                out["pose"][_stamp(msg)] = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        elif m.topic.endswith("/odometry"):
            t, p = msg.twist.twist, msg.pose.pose.position
            out["odometry"][_stamp(msg)] = [p.x, p.y, p.z, t.linear.x, t.linear.y, t.linear.z,
                                            t.angular.x, t.angular.y, t.angular.z]
        elif m.topic.endswith("/disturbance"):
            a = msg.accel
            out["disturbance"][_stamp(msg)] = [a.linear.x, a.linear.y, a.linear.z,
                                               a.angular.x, a.angular.y, a.angular.z]
        else:
            out["rotor_speeds"][_stamp(msg)] = [float(v) for v in msg.velocity]
    return out


@pytest.mark.integration
def test_a_foreign_client_on_the_users_domain_decodes_what_the_bag_holds(ros_env, tmp_path, monkeypatch):
    # the user's shell: ROS_DOMAIN_ID exported, no --domain-id given (here: this test's leased domain)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_env.domain_id))
    out = tmp_path / "foreign.json"
    bag = tmp_path / "bag"
    client = subprocess.Popen([sys.executable, str(CLIENT), "--out", str(out), "--inject-nan", "200",
                               "--duration", "90"], env=ros_env.env, cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        assert client.stdout.readline().strip() == "subscribed", client.stderr.read()
        log = io.StringIO()
        result = launch(CONFIG, "gpebo", duration=1.0, record={"bag_path": str(bag)}, stream=log, timeout=90,
                        # observer, recorder, the client; whose NaN poses are a second publisher on pose
                        node_params={"plant": {"wait_for_subscribers": 3}, "observer": {"single_publisher": False}})
        assert result.returncode == 0, log.getvalue()[-3000:]
        assert result.domain_id == ros_env.domain_id
        assert f"launch: ROS domain {ros_env.domain_id} (ROS_DOMAIN_ID)" in log.getvalue()
        client.wait(timeout=30)
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    assert client.returncode == 0, client.stderr.read()
    got = json.loads(out.read_text())
    assert got["injected"] > 50  # NaN poses really went out during the run
    assert got["nonfinite_commands"] == 0
    assert got["rotor_names"] == ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
    recorded = _bag_values(bag)
    for topic, values in recorded.items():
        theirs = {int(k): v for k, v in got[topic].items()}
        assert len(values) >= 1000, topic
        common = set(values) & set(theirs)
        assert len(common) >= 0.99 * len(values), (topic, len(common), len(values))
        for stamp in common:
            assert theirs[stamp] == values[stamp], (topic, stamp)  # same bytes, same floats
        assert all(math.isfinite(v) for vals in values.values() for v in vals), topic
