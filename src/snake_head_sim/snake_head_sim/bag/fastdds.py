"""Fast DDS settings that a ROS QoS profile cannot express, given to this process (replay, the
recorder) through a Fast DDS profile file named by :data:`PROFILES_ENV` before ``rclpy.init``.

Measured here (rmw_fastrtps, Fast DDS 2.14):

- A reader or writer keeps at most :data:`DEFAULT_MAX_SAMPLES` samples (Fast DDS's resource
  limit), whatever depth the ROS QoS asks for: a subscription of depth 10,000 held 5,000 unread
  messages and then acknowledged nothing more, and a keep-all writer blocks for 100 ms and
  fails once 5,000 samples are unacknowledged. ``reader_max_samples`` lifts the readers' limit
  (it costs no memory until the samples are there: the depth still bounds a keep-last queue).
- A reliable writer announces what it has (a heartbeat) every 3 s, and its readers acknowledge
  only then: the last messages of a burst stayed unacknowledged for 2.6-3.0 s, and a sample
  lost on the way waited as long to be sent again. ``heartbeat_period_s`` shortens that.

The user's own Fast DDS configuration (the variable set, or a ``DEFAULT_FASTRTPS_PROFILES.xml``
in the working directory, which the variable would replace) and other middlewares are left
alone. No ROS here.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator, Mapping, MutableMapping
from contextlib import contextmanager
from pathlib import Path

PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
DEFAULT_MAX_SAMPLES = 5000  # samples, Fast DDS's default resource limit per reader and writer
_CWD_PROFILES = "DEFAULT_FASTRTPS_PROFILES.xml"


def profile_xml(heartbeat_period_s: float | None = None, reader_max_samples: int | None = None) -> str:
    """A Fast DDS profiles document whose default writer heartbeats every ``heartbeat_period_s``
    and whose default reader keeps up to ``reader_max_samples`` samples (None: Fast DDS's own)."""
    parts = []
    if heartbeat_period_s is not None:
        if not heartbeat_period_s > 0.0:
            raise ValueError(f"heartbeat period must be > 0 s, got {heartbeat_period_s}")
        sec, nanosec = divmod(round(heartbeat_period_s * 1e9), 1_000_000_000)
        parts.append(f"""    <data_writer profile_name="snake_head_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>{sec}</sec><nanosec>{nanosec}</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
""")
    if reader_max_samples is not None:
        if reader_max_samples < 1:
            raise ValueError(f"reader max samples must be >= 1, got {reader_max_samples}")
        parts.append(f"""    <data_reader profile_name="snake_head_reader" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <max_samples>{reader_max_samples}</max_samples>
          <max_samples_per_instance>{reader_max_samples}</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
    </data_reader>
""")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n  <profiles>\n'
            + "".join(parts) + "  </profiles>\n</dds>\n")


def user_configured(environ: Mapping[str, str]) -> bool:
    """Whether Fast DDS is configured by the user already, or another middleware is selected."""
    rmw = environ.get("RMW_IMPLEMENTATION", "")
    return bool((rmw and not rmw.startswith("rmw_fastrtps")) or environ.get(PROFILES_ENV)
                or environ.get("FASTDDS_DEFAULT_PROFILES_FILE") or Path(_CWD_PROFILES).exists())


@contextmanager
def profile_in_environment(environ: MutableMapping[str, str] | None = None, **settings) -> Iterator[Path | None]:
    """Within the block, :data:`PROFILES_ENV` names a temporary :func:`profile_xml` of
    ``settings`` (rclpy must be initialised inside it); yields its path, or None when
    :func:`user_configured`. The variable and the file are gone afterwards."""
    environ = os.environ if environ is None else environ
    if user_configured(environ):
        yield None
        return
    with tempfile.TemporaryDirectory(prefix="snake_head_fastdds_") as tmp:
        path = Path(tmp) / "profiles.xml"
        path.write_text(profile_xml(**settings), encoding="utf-8")
        environ[PROFILES_ENV] = str(path)
        try:
            yield path
        finally:
            environ.pop(PROFILES_ENV, None)
