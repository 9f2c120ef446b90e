"""The bag writer and reader without ROS traffic: splitting by duration, metadata.yaml round
trip, a bag written by rosbags (an independent writer) read by ours, and a directory whose
metadata.yaml is gone."""

from __future__ import annotations

import yaml
from mcap_ros2._dynamic import serialize_dynamic
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from snake_head_sim.bag import msgdefs
from snake_head_sim.bag.metadata import metadata_from_dict
from snake_head_sim.bag.reader import format_info, iter_messages, open_bag
from snake_head_sim.bag.writer import BagWriter

T0 = 1_700_000_000_000_000_000  # ns
QOS = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
       "deadline": {"sec": 9223372036, "nsec": 854775807}, "lifespan": {"sec": 9223372036, "nsec": 854775807},
       "liveliness": "automatic", "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
       "avoid_ros_namespace_conventions": False}


def _float64(value: float) -> bytes:
    name = "std_msgs/msg/Float64"
    return serialize_dynamic(name, msgdefs.message_definition(name))[name]({"data": value})


def test_duration_split_keeps_one_metadata_file_that_reads_back(tmp_path):
    bag = tmp_path / "bag"
    with BagWriter(bag, max_bag_duration_ns=1_000_000_000) as writer:
        topic = writer.add_topic("/x", "std_msgs/msg/Float64", [QOS])
        for k in range(50):  # 0.1 s apart: 4.9 s of messages
            writer.write(topic, _float64(float(k)), T0 + k * 100_000_000)
    files = sorted(bag.glob("*.mcap"))
    assert [f.name for f in files] == [f"bag_{i}.mcap" for i in range(5)]
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    meta = metadata_from_dict(doc)
    assert [f.message_count for f in meta.files] == [10] * 5
    assert meta.message_count == 50 and meta.duration_ns == 4_900_000_000 and meta.start_ns == T0
    assert meta.topics[0].offered_qos_profiles == [QOS]
    assert metadata_from_dict(meta.to_dict()).to_dict() == doc
    info = open_bag(bag)
    assert not info.notes and info.metadata.message_count == 50
    assert [m.log_time_ns for m in iter_messages(info)] == [T0 + k * 100_000_000 for k in range(50)]
    assert [m.log_time_ns for m in iter_messages(info, start_ns=T0 + 2_450_000_000)][0] == T0 + 2_500_000_000


def test_a_bag_written_by_rosbags_reads_with_ours(tmp_path):
    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "rosbags_bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/y", "std_msgs/msg/Float64", typestore=store)
        Float64 = store.types["std_msgs/msg/Float64"]
        for k in range(5):
            writer.write(conn, T0 + k, store.serialize_cdr(Float64(data=float(k)), "std_msgs/msg/Float64"))
    info = open_bag(bag)
    assert [(t.name, t.type, t.message_count) for t in info.metadata.topics] == [("/y", "std_msgs/msg/Float64", 5)]
    assert [m.data for m in iter_messages(info)] == [_float64(float(k)) for k in range(5)]
    assert "Count: 5" in format_info(info)


def test_a_directory_without_metadata_is_rebuilt_from_its_files(tmp_path):
    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        topic = writer.add_topic("/x", "std_msgs/msg/Float64", [QOS])
        for k in range(3):
            writer.write(topic, _float64(float(k)), T0 + k)
    (bag / "metadata.yaml").unlink()
    info = open_bag(bag)
    assert info.metadata.message_count == 3 and info.metadata.topics[0].offered_qos_profiles == [QOS]
    assert any("no metadata.yaml" in note for note in info.notes)
    assert info.metadata.topics[0].type_hash == msgdefs.type_hash("std_msgs/msg/Float64")
