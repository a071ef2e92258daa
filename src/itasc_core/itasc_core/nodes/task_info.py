"""``itasc-task-info [--json] [--list] [TASK]``: the tasks the solver node can run, and what one of them is.

Builds the task's runtime (:mod:`itasc_core.tasks`) on its own cell, closes its loops at the nominal
posture, and prints its loops, coordinates, constraints and counts, then its ROS interface: the inputs
(topic, type, what each becomes), its own topics and services, phases, safety rules and parameters. With
``--json`` the counts are the keys ``loops``, ``joints``, ``primary_constraints``,
``inequality_constraints``, ``secondary_constraints``, ``uncertainty_coordinates``, ``measurements``
(plus descriptive lists under ``*_list`` keys and the interface under ``interface``).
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
    ros = info["interface"]
    lines += ["", "inputs:"]
    lines += [f"  {i['topic']} ({i['type']}, {i['qos']}): {i['becomes']}" for i in ros["inputs"]]
    lines += ["", "publishes (besides the commands, /itasc/outputs, /itasc/desired, /itasc/uncertainty, "
              "/diagnostics):"]
    lines += [f"  {p['topic']} ({p['type']}, {p['qos']}): {p['description']}" for p in ros["publications"]]
    lines += ["", "services (besides /itasc/enable):"]
    lines += [f"  {s['name']} ({s['type']}): {s['description']}" for s in ros["services"]] or ["  none"]
    lines += ["", f"phases: {' -> '.join(ros['phases'])} (starts in {ros['start_phase']})", "", "safety rules:"]
    lines += [f"  {r['name']}: {r['condition']} -> {r['action']}" for r in ros["safety"]] or ["  none"]
    lines += ["", "parameters of the task (besides the node's and weights.*, gains.*, desired.*):"]
    lines += [f"  {p['name']} = {p['default']!r}{' (read-only)' if p['read_only'] else ''}: {p['description']}"
              for p in ros["parameters"]] or ["  none"]
    return "\n".join(lines)


def task_info(name: str, config: str | None = None) -> dict:
    """The summary of task ``name`` built on its own cell, with its ROS interface under ``interface``.
    Raises ValueError for an unknown task, the errors of its build otherwise."""
    from itasc_core import tasks
    from itasc_core.model.robots import RobotScene
    from itasc_core.runtime import describe

    rt = tasks.load(name, config)
    urdf, joints = rt.default_cell()
    rt.build(RobotScene(urdf, joints))
    info = rt.task.summary()
    info["task"] = rt.name or info["task"]
    info["interface"] = describe(rt)
    return info


def main(argv: list[str] | None = None) -> int:
    from itasc_core import tasks

    parser = argparse.ArgumentParser(prog="itasc-task-info", description=__doc__.split("\n\n")[0])
    parser.add_argument("task", nargs="?", default="contour_following",
                        help="a registered task name (default contour_following; --list lists them) or "
                             "package.module:function")
    parser.add_argument("--list", action="store_true", help="list the tasks the solver node can run")
    parser.add_argument("--config", default=None, help="the task's configuration file (default: its own)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = parser.parse_args(argv)
    try:
        if args.list:
            known = tasks.registered()
            out = (json.dumps(known, indent=2) if args.json
                   else "\n".join(f"{name:24s} {target}" for name, target in sorted(known.items())))
        else:
            info = task_info(args.task, args.config)
            out = json.dumps(info, indent=2) if args.json else _text(info)
    except ValueError as e:
        print(f"itasc-task-info: {e}", file=sys.stderr)
        return 2
    except (OSError, KeyError, RuntimeError) as e:
        print(f"itasc-task-info: cannot build task {args.task!r}: {e}", file=sys.stderr)
        return 1
    try:
        print(out)
    except BrokenPipeError:  # piped into head: not an error of ours
        sys.stderr.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
