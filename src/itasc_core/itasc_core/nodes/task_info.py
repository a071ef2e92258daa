"""``itasc-task-info [--json] [TASK]``: the loops, coordinates, constraints and counts of a task.

Builds the task from its definition (:mod:`itasc_core.tasks`) and the
project's configuration, closes its loops at the nominal posture, and prints
what shared/TASK.md's "Totals" list. With ``--json`` the counts are the keys
``loops``, ``joints``, ``primary_constraints``, ``inequality_constraints``,
``secondary_constraints``, ``uncertainty_coordinates``, ``measurements``
(plus descriptive lists under ``*_list`` keys).
"""

from __future__ import annotations

import argparse
import json
import sys

COUNT_KEYS = ("loops", "joints", "primary_constraints", "inequality_constraints", "secondary_constraints",
              "uncertainty_coordinates", "measurements")


def _text(info: dict) -> str:
    lines = [f"task {info['task']}: {info['description']}", ""]
    for k in COUNT_KEYS:
        lines.append(f"  {k.replace('_', ' '):26s} {info[k]}")
    lines += ["", "loops:"]
    for lp in info["loop_list"]:
        lines.append(f"  {lp['name']}: {lp['description']}")
        lines.append(f"     o1 on {lp['o1']}, o2 on {lp['o2']}")
        lines.append(f"     chi_fI {lp['chi_fI']}  chi_fII {lp['chi_fII']}  chi_fIII {lp['chi_fIII']}")
        lines.append(f"     uncertainty {lp['uncertainty']}")
    lines += ["", f"uncertainty coordinates: {', '.join(info['uncertainty_list'])}", "", "constraints:"]
    for c in info["constraint_list"]:
        rel = {"eq": "=", "ge": ">=", "le": "<=", "vel": "d/dt ="}[c["kind"]]
        des = "(trajectory)" if c["desired"] is None else f"{c['desired']:g}"
        lines.append(f"  level {c['level']}  {c['name']:6s} {c['output']} {rel} {des}"
                     f"   K_p {c['gain']:g}, weight {c['weight']:g}")
    lines += ["", "measurements:"]
    for m in info["measurement_list"]:
        where = f"{m['loop']}." if m["loop"] else ""
        ext = "  (external estimate)" if m["external"] else ""
        lines.append(f"  {m['name']}: {m['gain']:g} * {where}{m['coordinate']} + {m['offset']:g} [{m['unit']}]{ext}")
    lines += ["", f"joints: {', '.join(info['joint_names'])}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from itasc_core.tasks import TASKS, builder

    parser = argparse.ArgumentParser(prog="itasc-task-info", description=__doc__.split("\n\n")[0])
    parser.add_argument("task", nargs="?", default="contour_following",
                        help=f"task name (default contour_following); one of: {', '.join(sorted(TASKS))}")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = parser.parse_args(argv)
    try:
        build = builder(args.task)
    except KeyError as e:
        print(f"itasc-task-info: {e.args[0]}", file=sys.stderr)
        return 2
    try:
        task = build()
    except (OSError, ValueError, KeyError, RuntimeError) as e:
        print(f"itasc-task-info: cannot build task {args.task!r}: {e}", file=sys.stderr)
        return 1
    info = task.summary()
    try:
        print(json.dumps(info, indent=2) if args.json else _text(info))
    except BrokenPipeError:  # piped into head: not an error of ours
        sys.stderr.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
