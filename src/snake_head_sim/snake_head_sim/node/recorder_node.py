"""``recorder_node`` (``ros2 run snake_head_sim recorder_node``, ``python -m snake_head_sim.node.recorder_node``):
the recorder as a node with parameters (``config/recorder.yaml``); see :mod:`.bag.commands`."""

from __future__ import annotations

from snake_head_sim.bag.commands import recorder_main


def main(args: list[str] | None = None) -> None:
    recorder_main(args)


if __name__ == "__main__":
    main()
