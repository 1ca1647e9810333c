"""The nodes heard on a DroneCAN bus: their NodeStatus, silence, restarts and node-id conflicts.

Every node announces itself with ``uavcan.protocol.NodeStatus`` at least once a second (``MAX_BROADCASTING_PERIOD_MS``)
and is offline after ``OFFLINE_TIMEOUT_MS`` (3 s) without it. This table keeps, per node id, what the node said
(health, mode, uptime, vendor status code) and what the bus showed:

- *silent*: heard before, nothing from it for ``silent_after_s`` (each fall into silence counted);
- *restart*: its uptime went backwards (a node reboot);
- *conflict*: two devices configured with one node id. Their NodeStatus uptimes interleave, so the uptime goes
  backwards again and again: a second step back within :data:`CONFLICT_WINDOW_S` of the previous one is reported
  as a node-id conflict (one reboot steps back once). Their transfer ids interleave too, which shows as
  ``duplicate_transfer`` and ``out_of_order`` rejections of that node's messages.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Two uptime steps back within this long (s of receive time) are two devices on one node id, not a reboot.
CONFLICT_WINDOW_S = 30.0

HEALTH_NAMES = ("ok", "warning", "error", "critical")
MODE_NAMES = {0: "operational", 1: "initialization", 2: "maintenance", 3: "software_update", 7: "offline"}


@dataclass
class Node:
    """What is known of one node id."""

    node_id: int
    first_seen: float
    last_seen: float
    transfers: int = 0
    health: int | None = None  # NodeStatus.health, None before the first NodeStatus
    mode: int | None = None
    uptime_s: int | None = None
    vendor_status: int = 0
    statuses: int = 0
    restarts: int = 0
    last_restart: float | None = None
    conflicts: int = 0
    silent: bool = False
    silences: int = 0

    def snapshot(self, now: float) -> dict[str, object]:
        return {
            "health": None if self.health is None else HEALTH_NAMES[self.health],
            "mode": None if self.mode is None else MODE_NAMES.get(self.mode, str(self.mode)),
            "uptime_s": self.uptime_s,
            "vendor_status": self.vendor_status,
            "transfers": self.transfers,
            "statuses": self.statuses,
            "restarts": self.restarts,
            "conflict": self.conflicts > 0,
            "conflicts": self.conflicts,
            "silent": self.silent,
            "silences": self.silences,
            "first_seen": self.first_seen,
            "last_seen_s_ago": round(max(0.0, now - self.last_seen), 6),
        }


class NodeTable:
    """The nodes of one bus, updated by the decoder (all times are receive times, s)."""

    def __init__(self, *, silent_after_s: float) -> None:
        self._silent_after = silent_after_s
        self.nodes: dict[int, Node] = {}

    def heard(self, node_id: int, t: float) -> Node:
        """A transfer from ``node_id`` arrived at ``t``."""
        node = self.nodes.get(node_id)
        if node is None:
            node = self.nodes[node_id] = Node(node_id, t, t)
        node.last_seen = max(node.last_seen, t)
        node.transfers += 1
        node.silent = False
        return node

    def status(self, node: Node, health: int, mode: int, uptime_s: int, vendor: int, t: float) -> str | None:
        """A NodeStatus; returns ``"restart"`` or ``"conflict"`` when the uptime says so, else None."""
        event = None
        if node.uptime_s is not None and uptime_s < node.uptime_s:
            if node.last_restart is not None and t - node.last_restart <= CONFLICT_WINDOW_S:
                node.conflicts += 1
                event = "conflict"
            else:
                node.restarts += 1
                event = "restart"
            node.last_restart = t
        node.health, node.mode, node.uptime_s, node.vendor_status = health, mode, uptime_s, vendor
        node.statuses += 1
        return event

    def check_silence(self, now: float) -> list[Node]:
        """Mark the nodes silent for ``silent_after_s`` at ``now``; returns those newly silent."""
        fallen = []
        for node in self.nodes.values():
            if not node.silent and now - node.last_seen > self._silent_after:
                node.silent = True
                node.silences += 1
                fallen.append(node)
        return fallen

    def snapshot(self, now: float) -> dict[str, dict[str, object]]:
        return {str(n): self.nodes[n].snapshot(now) for n in sorted(self.nodes)}
