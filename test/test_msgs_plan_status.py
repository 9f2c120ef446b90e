"""Plan status codec: DiagnosticStatus ↔ PlanStatus."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from hypothesis import given, strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from snake_head_msgs_py import PlanStatus, plan_status_from_msg, plan_status_to_msg
from snake_head_msgs_py.plan_status import _FLOAT_REPR

keys = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), min_size=1, max_size=20)
texts = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=30)
values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), texts.filter(lambda s: not _FLOAT_REPR.fullmatch(s)))
statuses = st.builds(
    PlanStatus,
    level=st.sampled_from(["OK", "WARN", "ERROR"]),
    message=texts,
    goal_id=texts,
    values=st.dictionaries(keys, values, max_size=8),
)


def test_to_msg_builds_the_expected_message():
    status = PlanStatus(
        level="ERROR",
        message="refused: goal unreachable",
        goal_id="1700000000000000000",
        values={"discretization_error": 0.1, "method": "modified", "planning_ms": 12,
                "min_obstacle_distance": math.nan},
    )
    assert plan_status_to_msg(status) == DiagnosticStatus(
        level=DiagnosticStatus.ERROR,
        name="snake_head_planner",
        message="refused: goal unreachable",
        hardware_id="1700000000000000000",
        values=[
            KeyValue(key="discretization_error", value="0.1"),
            KeyValue(key="method", value="modified"),
            KeyValue(key="planning_ms", value="12.0"),
            KeyValue(key="min_obstacle_distance", value="nan"),
        ],
    )


@pytest.mark.parametrize("level, code", [("OK", b"\x00"), ("WARN", b"\x01"), ("ERROR", b"\x02")])
def test_levels(level, code):
    msg = plan_status_to_msg(PlanStatus(level, "", "g", {}))
    assert msg.level == code
    assert plan_status_from_msg(msg).level == level


@given(statuses)
def test_round_trip_exact(status):
    msg = plan_status_to_msg(status)
    back = plan_status_from_msg(msg)
    assert back == status
    assert list(back.values) == list(status.values)  # order kept
    for key, value in status.values.items():
        assert type(back.values[key]) is type(value)
        if isinstance(value, float) and not math.isnan(value):
            assert back.values[key] == value
    assert plan_status_from_msg(deserialize_message(serialize_message(msg), DiagnosticStatus)) == status


@given(st.floats(allow_nan=False))
def test_floats_are_written_with_repr(x):
    msg = plan_status_to_msg(PlanStatus("OK", "", "g", {"x": x}))
    assert msg.values[0].value == repr(x)


def test_numbers_parse_back_strings_stay():
    msg = DiagnosticStatus(
        level=DiagnosticStatus.WARN,
        name="snake_head_planner",
        values=[
            KeyValue(key="a", value="1e-05"),
            KeyValue(key="b", value="-inf"),
            KeyValue(key="c", value="curvature_torsion"),
            KeyValue(key="d", value="3"),
            KeyValue(key="e", value="1_000"),
            KeyValue(key="f", value=" 2.0"),
            KeyValue(key="g", value=""),
        ],
    )
    values = plan_status_from_msg(msg).values
    assert values == {"a": 1e-05, "b": -math.inf, "c": "curvature_torsion", "d": 3.0, "e": "1_000",
                      "f": " 2.0", "g": ""}


def test_numpy_and_int_values_become_floats():
    status = PlanStatus("OK", "", "g", {"a": np.float64(0.5), "b": np.int64(3), "c": np.float32(0.25)})
    assert status.values == {"a": 0.5, "b": 3.0, "c": 0.25}
    assert all(type(v) is float for v in status.values.values())


def test_values_are_read_only_and_copied():
    source = {"a": 1.0}
    status = PlanStatus("OK", "", "g", source)
    source["a"] = 2.0
    assert status.values["a"] == 1.0
    with pytest.raises(TypeError):
        status.values["a"] = 3.0  # type: ignore[index]


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(level="FATAL"), r"level must be one of \['OK', 'WARN', 'ERROR'\], got 'FATAL'"),
        (dict(level="ok"), r"level must be one of .* got 'ok'"),
        (dict(message=3), r"plan status message must be a string, got 3"),
        (dict(goal_id=None), r"plan status goal_id must be a string, got None"),
        (dict(values=[("a", 1.0)]), r"plan status values must be a mapping"),
        (dict(values={"a": True}), r"plan status value 'a' must be a float, int or str, got True"),
        (dict(values={"a": [1.0]}), r"plan status value 'a' must be a float, int or str, got \[1\.0\]"),
        (dict(values={"": 1.0}), r"value keys must be non-empty strings, got ''"),
        (dict(values={1: 1.0}), r"value keys must be non-empty strings, got 1"),
    ],
)
def test_bad_status_rejected(kwargs, pattern):
    fields = dict(level="OK", message="m", goal_id="g", values={})
    fields.update(kwargs)
    with pytest.raises(ValueError, match=pattern):
        PlanStatus(**fields)


def test_stale_level_rejected():
    msg = DiagnosticStatus(level=DiagnosticStatus.STALE, name="snake_head_planner")
    with pytest.raises(ValueError, match=r"level must be one of OK/WARN/ERROR .* got b'\\x03'"):
        plan_status_from_msg(msg)


def test_other_name_rejected_unless_unchecked():
    msg = DiagnosticStatus(level=DiagnosticStatus.OK, name="battery")
    with pytest.raises(ValueError, match=r"plan status name must be 'snake_head_planner', got 'battery'"):
        plan_status_from_msg(msg)
    assert plan_status_from_msg(msg, expected_name=None).level == "OK"


def test_repeated_key_rejected():
    msg = DiagnosticStatus(
        name="snake_head_planner", values=[KeyValue(key="k", value="1"), KeyValue(key="k", value="2")]
    )
    with pytest.raises(ValueError, match=r"value key 'k' appears more than once"):
        plan_status_from_msg(msg)


def test_nan_values_compare_equal():
    assert PlanStatus("OK", "", "g", {"d": math.nan}) == PlanStatus("OK", "", "g", {"d": float("nan")})
    assert PlanStatus("OK", "", "g", {"d": 1.0}) != PlanStatus("OK", "", "g", {"d": "1.0"})
