"""Subcommands of ``plyteam``: each module defines ``add_arguments(parser)`` and ``run(args)``.

Their one-line helps live here, so that ``plyteam -h`` and the parser of one command import no other.
"""

COMMANDS: dict[str, str] = {
    "analyze": "analyse a plybook: ply properties, gripper options, dependency matrix (writes analysis.json)",
    "plan": "schedule a plybook (traditional / simple / parallel / optimal) and write the plan JSON",
    "compare": "run every approach on a plybook and compare makespans (table, plans and Gantt charts)",
    "simulate": "simulate a plan in Blender: cloth plies, robot rigs, checks (simulation.json) and an AVI video",
    "drape": "drape a flat pattern (DXF) on a tool surface from a seed point and fibre direction (writes an OBJ)",
    "generate": "generate a synthetic plybook and its cell on a half cylinder, quarter cylinder, plate, half cone or twisted trough",
    "export": "export robot programs (KUKA KRL, ROS 2 bag, CSV) of a plan, checked and replayed",
}
