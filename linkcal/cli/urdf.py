"""``linkcal import-urdf`` and ``linkcal export-urdf``: chain files from and to URDF robot descriptions.

The conversions are :func:`linkcal.kinematics.urdf.chain_from_urdf` and
:func:`linkcal.kinematics.urdf.write_urdf`; ``import-urdf`` also asks the
identifiability report (thesis chapter 4) which parameters to hold, so that
the written chain file calibrates as it stands.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from linkcal.cli.args import check_report_limits, float_range, non_negative_int, plausible_number, printable_name
from linkcal.errors import InputError
from linkcal.files import check_output
from linkcal.kinematics.units import ANGLE, LENGTH, PLAUSIBLE, TO_SI

__all__ = ["register"]


def _six_numbers(text: str) -> np.ndarray:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 6:
        raise argparse.ArgumentTypeError(f"expected six comma-separated numbers X,Y,Z,ROLL,PITCH,YAW, got {len(parts)}")
    return np.array([plausible_number(p, LENGTH if i < 3 else ANGLE, "mm" if i < 3 else "deg")
                     for i, p in enumerate(parts)])


#: what the identifiability report's rows are, for each --measurement
_ROWS = {"pose": "full-pose rows", "position": "position rows"}


def _command_import(args) -> int:
    from linkcal.identification.identifiability import MEASUREMENT_ROWS, identifiability_report
    from linkcal.kinematics.chainwriter import write_chain
    from linkcal.kinematics.frames import frame_parameter_names
    from linkcal.kinematics.urdf import chain_from_urdf

    out = check_output(args.out, [args.urdf], "--out")
    world = None
    if args.world_to_base is not None:
        world = args.world_to_base.copy()
        world[:3] *= 1e-3
        world[3:] = np.radians(world[3:])
    chain = chain_from_urdf(args.urdf, args.base, args.tip, parameters=args.parameters, world_to_base=world,
                            length_bound=args.length_bound_mm * 1e-3, angle_bound=np.radians(args.angle_bound_deg))
    # the removal test's flags are not written: only the rank and the held set are
    check_report_limits(chain, args.poses, args, "--poses", measurement=args.measurement, removal=False)
    per_pose = MEASUREMENT_ROWS[args.measurement].stop
    if args.poses * per_pose < len(chain.parameters):
        print(f"warning: {args.poses} poses give {args.poses * per_pose} {_ROWS[args.measurement]} for "
              f"{len(chain.parameters)} parameters, so the rank cannot exceed {args.poses * per_pose} and "
              f"parameters that more poses would identify are held; give --poses "
              f"{-(-len(chain.parameters) // per_pose)} or more", file=sys.stderr)
    # frames first (calibrate registers them), then the joint offsets: the proposal holds link corrections
    report = identifiability_report(chain, n_poses=args.poses, seed=args.seed, measurement=args.measurement,
                                    removal=False,
                                    prefer_free=frame_parameter_names(chain) + chain.joint_offset_parameters())
    held = report.held_constant if args.hold == "proposed" else []
    chain = chain.with_held(held)
    rows = _ROWS[args.measurement]
    header = (f"imported by linkcal import-urdf from {Path(args.urdf).name}: {args.base} to {args.tip}, "
              f"parameters: {args.parameters}\n"
              f"identifiability ({rows}, {report.n_poses} random configurations, seed {args.seed}): "
              f"rank {report.rank} of {len(chain.parameters)} parameters; "
              + (f"{len(held)} held as the report proposes" if held else "none held"))
    write_chain(chain, out, header=header)
    summary = {"chain": str(out), "joints": list(chain.joints), "closures": [c.name for c in chain.closures],
               "parameters": len(chain.parameters), "rank": report.rank, "held": list(held),
               "measurement": args.measurement,
               "dependent_groups": report.dependent_groups}
    if args.json:
        print(json.dumps(summary, allow_nan=False))
        return 0
    print(f"{chain.name}: {chain.n_joints} joints ({', '.join(chain.joints)}), {len(chain.parameters)} parameters")
    if chain.closures:
        print("mimic joints: " + ", ".join(f"{c.name} = {c.multiplier:g} · {c.crank_joint}" for c in chain.closures))
    print(f"identifiable (rank, {rows}): {report.rank}; "
          + (f"held constant: {', '.join(held)}" if held else "no parameter held"))
    print(f"wrote {out}")
    return 0


def _command_export(args) -> int:
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.kinematics.urdf import export_urdf_into, write_urdf

    inputs = [Path(args.chain)] + ([Path(args.into)] if args.into else [])
    out = check_output(args.out, inputs, "--out")
    chain = load_chain(args.chain)
    if args.into is None:
        for flag, given in (("--offsets", args.offsets), ("--frames", args.frames)):
            if given is not None:
                raise InputError(f"{flag} applies to --into (a calibrated chain written into the robot's URDF)", flag)
        write_urdf(chain, out, robot_name=args.robot_name,
                   header=f"written by linkcal export-urdf from {chain.source or chain.name}")
        tip = (chain.urdf or {}).get("tip", "tool")
        if args.json:
            print(json.dumps({"urdf": str(out), "base_link": "world", "tip_link": tip, "joints": list(chain.joints)},
                             allow_nan=False))
            return 0
        print(f"{chain.name}: wrote {out} (links world ... {tip}; joints {', '.join(chain.joints)})")
        return 0
    if args.robot_name is not None:
        raise InputError("--robot-name does not apply to --into: the robot keeps its URDF's name", "--robot-name")
    export = export_urdf_into(chain, args.into, offsets=args.offsets or "origin", frames=args.frames or "beside",
                              world_link=args.world_link, tool_link=args.tool_link)
    for side in export.side_files(out).values():
        check_output(side, inputs)
    for note in export.warnings:
        print(f"warning: {note}", file=sys.stderr)
    paths = export.write(out)
    if args.json:
        print(json.dumps({"urdf": str(out), "files": {k: str(v) for k, v in paths.items()},
                          "changes": [{"line": c.line, "element": c.element, "attribute": c.attribute,
                                       "original": c.original, "calibrated": c.calibrated} for c in export.changes],
                          "warnings": export.warnings}, allow_nan=False))
        return 0
    print(f"{chain.name}: wrote {out}, a copy of {args.into} with {len(export.changes)} changes:")
    for change in export.changes:
        print(f"  {change}")
    for key, path in paths.items():
        if key != "urdf":
            print(f"wrote {path}")
    return 0


def register(subparsers) -> None:
    """Add the ``import-urdf`` and ``export-urdf`` subcommands."""
    from linkcal.cli.args import add_report_limits, int_range
    from linkcal.kinematics.urdf import EXPORT_DECIMALS, FRAME_MODES, MEASUREMENTS, OFFSET_MODES, PARAMETERISATIONS

    imp = subparsers.add_parser(
        "import-urdf", help="the serial chain between two links of a URDF as a chain file",
        description="Read the chain from --base to --tip of a URDF (read with lxml and checked attribute by "
                    "attribute) and write it as a chain file of URDF rows: joint names and limits from the URDF, "
                    "nominal values from the origins, fixed joints folded into the next origin, mimic joints as "
                    "mimic closures, plus a world-to-base and a tool transform of six parameters each. The "
                    "identifiability report (with the rows of --measurement) proposes which parameters to hold; "
                    "they are held in the file unless --hold none.")
    imp.add_argument("urdf", metavar="ROBOT.urdf")
    imp.add_argument("--base", required=True, metavar="LINK", help="the base link (the chain's frame 0)")
    imp.add_argument("--tip", required=True, metavar="LINK", help="the link the tool transform starts from")
    imp.add_argument("--out", required=True, metavar="CHAIN.yaml")
    imp.add_argument("--parameters", choices=PARAMETERISATIONS, default="correction",
                     help="which quantities become parameters: 'correction' (default) six correction parameters "
                          "after each joint's origin, starting at zero (regular at any origin); 'origin' the "
                          "origin's own x, y, z, roll, pitch, yaw (singular where a pitch is ±90 deg); "
                          "'joint-offsets' one offset per joint about (revolute, an angle) or along (prismatic, a "
                          "length) the joint's own axis, the origins fixed; 'base-tool' only the world-to-base and "
                          "tool transforms. The world-to-base and tool transforms have six parameters at every level")
    imp.add_argument("--measurement", choices=MEASUREMENTS, default="pose",
                     help="the rows the identifiability report judges the proposed held set with: 'pose' (default; "
                          "position and orientation, six rows per pose) or 'position' (three rows per pose, for "
                          "a table of tracker points)")
    imp.add_argument("--world-to-base", type=_six_numbers, metavar="X,Y,Z,ROLL,PITCH,YAW",
                     help="nominal pose of the base link in the measuring instrument's frame, mm and deg "
                          "(URDF roll-pitch-yaw); default identity")
    imp.add_argument("--hold", choices=("proposed", "none"), default="proposed",
                     help="hold the parameters the identifiability report proposes (default) or none")
    # no larger than a chain file accepts (100 m, 720 deg), so the written file reads back
    imp.add_argument("--length-bound-mm", type=float_range(0.0, PLAUSIBLE[LENGTH] / TO_SI[LENGTH]["mm"], low_open=True),
                     default=10.0, metavar="MM",
                     help="allowed change of each length parameter in calibration (default 10 mm)")
    imp.add_argument("--angle-bound-deg", type=float_range(0.0, PLAUSIBLE[ANGLE] / TO_SI[ANGLE]["deg"], low_open=True),
                     default=float(np.degrees(0.1)), metavar="DEG",
                     help="allowed change of each angle parameter in calibration (default 5.73 deg = 0.1 rad)")
    imp.add_argument("--poses", type=int_range(1), default=120, metavar="N",
                     help="random configurations of the identifiability report (default 120)")
    imp.add_argument("--seed", type=non_negative_int, default=0, help="seed of those configurations (default 0)")
    add_report_limits(imp)
    imp.add_argument("--json", action="store_true", help="print one JSON object")
    imp.set_defaults(handler=_command_import)

    exp = subparsers.add_parser(
        "export-urdf", help="a chain file (calibrated ones included) as a URDF, or written into the robot's URDF",
        description="With --into ROBOT.urdf: write a copy of the robot's own URDF in which only the <origin> of "
                    "each calibrated joint changes (xyz, rpy, with %d decimals in m and rad; names, comments, "
                    "meshes, limits and unknown tags stay as they are); the chain's base and tip links and "
                    "joints must be in the file, with the same types and axes. The instrument frames "
                    "(world-to-base, tool) go to CALIBRATED.frames.yaml and a URDF fragment "
                    "CALIBRATED.frames.urdf beside --out, or into the file with --frames into. Without --into: "
                    "write the chain as a new URDF whose forward kinematics equals the chain's: links 'world' "
                    "(the measuring frame), the base, one link per joint and the tip (a chain imported from a "
                    "URDF keeps its tip link's name, else 'tool'); DH rows become joints about z. A "
                    "parallelogram or mimic closure becomes a <mimic> joint; a general four-bar cannot be "
                    "written in URDF and is refused. Effort and velocity limits are not known to a chain file "
                    "and are written as 0." % EXPORT_DECIMALS)
    exp.add_argument("chain", metavar="CHAIN.yaml", help="a chain file (format: data/README.md)")
    exp.add_argument("--out", required=True, metavar="ROBOT.urdf")
    exp.add_argument("--into", metavar="ROBOT.urdf",
                     help="the robot's own URDF to write the calibrated origins into (normally the file the chain "
                          "was imported from; another file is a warning)")
    exp.add_argument("--offsets", choices=OFFSET_MODES,
                     help="with --into: joint offsets folded into each joint's origin about its axis ('origin', the "
                          "default; exact), written to CALIBRATED.offsets.yaml (joint name, offset in rad or m) for "
                          "a controller that applies them at the encoder ('file'), or both")
    exp.add_argument("--frames", choices=FRAME_MODES,
                     help="with --into: the calibrated instrument frames as side files ('beside', the default) or as "
                          "two new fixed joints and links in the URDF ('into'): the instrument frame a child of the "
                          "base link, the tool frame a child of the tip link")
    exp.add_argument("--world-link", default="calibration_world", metavar="NAME",
                     help="the instrument frame's link (default calibration_world; its joint NAME_joint)")
    exp.add_argument("--tool-link", default="calibrated_tool", metavar="NAME",
                     help="the calibrated tool frame's link (default calibrated_tool; its joint NAME_joint)")
    exp.add_argument("--robot-name", type=printable_name, metavar="NAME",
                     help="the <robot name> (default: the chain's name; not with --into)")
    exp.add_argument("--json", action="store_true", help="print one JSON object")
    exp.set_defaults(handler=_command_export)
