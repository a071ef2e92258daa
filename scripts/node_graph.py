#!/usr/bin/env python3
"""Draw the node graph (docs/node_graph.svg): the nodes as boxes, the main topics as arrows.

Usage: ``python scripts/node_graph.py [OUT.svg]``. Rerun it when a node or a topic of the interface
contract (docs/design.md) changes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

#: node -> (x, y) centre of its box, in axes units
NODES = {
    "sim_bridge\n(PyBullet cell,\nor a real cell)": (0.14, 0.50),
    "people_tracker": (0.50, 0.90),
    "contour_estimator\n(vision)": (0.50, 0.10),
    "solver\n(task model, EKF,\nprioritised solver)": (0.86, 0.50),
}
#: (from, to, label, side): the topics between the nodes; side shifts an arrow (and its label) off the
#: line between the boxes' centres so the two directions between a pair do not overlap
EDGES = [
    (0, 1, "/scan", 0.0),
    (0, 2, "/camera2/image_raw,\ncamera_info", 0.0),
    (0, 3, "/joint_states, /ft_sensor/wrench,\n/laser_distance/range", 0.04),
    (3, 0, "/joint_velocity_controller/commands", 0.04),
    (1, 3, "/people/closest", 0.035),
    (3, 1, "/people/reference_point", 0.035),
    (2, 3, "/contour/tangent", 0.035),
    (3, 2, "/itasc/contact", 0.035),
]
def draw(out: Path) -> None:
    plt.rcParams["svg.fonttype"] = "none"  # text stays text: small and searchable
    fig, ax = plt.subplots(figsize=(9, 5.6))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    names = list(NODES)
    for name in names:
        x, y = NODES[name]
        ax.add_patch(FancyBboxPatch((x - 0.11, y - 0.075), 0.22, 0.15, boxstyle="round,pad=0.01",
                                    fc="#e8eef7", ec="#2b4c7e", lw=1.5))
        ax.text(x, y, name, ha="center", va="center", fontsize=9)
    for a, b, label, side in EDGES:
        (x0, y0), (x1, y1) = NODES[names[a]], NODES[names[b]]
        dx, dy = x1 - x0, y1 - y0
        n = (dx * dx + dy * dy) ** 0.5
        ox, oy = -dy / n * side, dx / n * side  # to the left of the arrow's direction
        ax.annotate("", xy=(x1 + ox, y1 + oy), xytext=(x0 + ox, y0 + oy),
                    arrowprops=dict(arrowstyle="-|>", color="#444", lw=1.2, shrinkA=45, shrinkB=45))
        k = (2.6 if abs(dy) < 1e-9 else 2.2) if side else 0.0
        ax.text((x0 + x1) / 2 + k * ox, (y0 + y1) / 2 + k * oy, label, ha="center", va="center",
                fontsize=7.5, color="#222", bbox=dict(fc="white", ec="none", pad=0.5))
    ax.text(0.5, -0.02, "every arrow is a standard ROS 2 message; each box is a process of its own",
            ha="center", va="center", fontsize=8, style="italic", color="#555")
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "node_graph.svg"
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    draw(target)
    print(f"node graph: wrote {target}")
