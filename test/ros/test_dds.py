"""apply_dds_defaults / child_environment: what they set, and what they leave alone."""

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.ros import dds

FASTDDS_NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_defaults_fill_unset_variables():
    env = {}
    dds.apply_dds_defaults(env)
    assert env == {
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(dds.LOOPBACK_PROFILE),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }


def test_defaults_keep_variables_the_user_set():
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    dds.apply_dds_defaults(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/mine.xml"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"


@pytest.mark.parametrize("value", ["network", "NETWORK", " network "])
def test_network_mode_changes_nothing(value):
    env = {"QUAD_GPEBO_DDS": value}
    dds.apply_dds_defaults(env)
    assert env == {"QUAD_GPEBO_DDS": value}


@pytest.mark.parametrize("value", ["", "loopback"])
def test_loopback_mode_is_the_default(value):
    env = {"QUAD_GPEBO_DDS": value}
    dds.apply_dds_defaults(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_unknown_mode_is_a_config_error():
    with pytest.raises(ConfigError, match="QUAD_GPEBO_DDS.*network"):
        dds.apply_dds_defaults({"QUAD_GPEBO_DDS": "netwrok"})


def test_child_environment_copies_and_extends_base():
    base = {"PATH": "/bin"}
    env = dds.child_environment(42, base=base)
    assert base == {"PATH": "/bin"}
    assert env["PATH"] == "/bin"
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["PYTHONUNBUFFERED"] == "1"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_child_environment_keeps_domain_of_base_when_none():
    assert dds.child_environment(base={"ROS_DOMAIN_ID": "7"})["ROS_DOMAIN_ID"] == "7"


@pytest.mark.parametrize("bad", [-1, 233, 1.5, True, "3"])
def test_child_environment_rejects_bad_domain(bad):
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID"):
        dds.child_environment(bad, base={})


def test_profile_is_loopback_only_default_participant():
    root = ET.parse(dds.LOOPBACK_PROFILE).getroot()
    participant = root.find(f"{FASTDDS_NS}profiles/{FASTDDS_NS}participant")
    assert participant.get("is_default_profile") == "true"
    assert participant.findtext(f"{FASTDDS_NS}rtps/{FASTDDS_NS}useBuiltinTransports") == "false"
    used = {e.text for e in participant.iter(f"{FASTDDS_NS}transport_id")}
    for descriptor in root.iter(f"{FASTDDS_NS}transport_descriptor"):
        if descriptor.findtext(f"{FASTDDS_NS}transport_id") not in used:
            continue
        kind = descriptor.findtext(f"{FASTDDS_NS}type")
        assert kind in ("UDPv4", "SHM"), kind
        if kind == "UDPv4":
            allowed = [a.text for a in descriptor.iter(f"{FASTDDS_NS}address")]
            assert allowed == ["127.0.0.1"]


def test_module_does_not_import_rclpy():
    code = "import sys, quad_gpebo_control.ros.dds; print('rclpy' in sys.modules)"
    repo = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=repo)
    assert out.stdout.strip() == "False"


def test_pytest_process_itself_is_on_loopback():
    import os

    assert os.environ["QUAD_GPEBO_DDS"] == "loopback"
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(dds.LOOPBACK_PROFILE)
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 10 <= int(os.environ["ROS_DOMAIN_ID"]) < 100


def test_ros_env_fixture(ros_env):
    assert 10 <= ros_env.domain_id < 100
    assert ros_env.env["ROS_DOMAIN_ID"] == str(ros_env.domain_id)
    assert ros_env.env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(dds.LOOPBACK_PROFILE)


def test_two_leases_of_the_same_test_id_never_share_a_domain():
    from conftest import DomainLease

    first, second = DomainLease("same-test-id"), DomainLease("same-test-id")
    try:
        assert first.domain_id != second.domain_id
    finally:
        first.release()
        second.release()
    again = DomainLease("same-test-id")  # released: the first choice is free again
    assert again.domain_id == first.domain_id
    again.release()
