"""``linkcal import-urdf`` and ``linkcal export-urdf``: chain files from and to URDF robot descriptions.

The conversions are :func:`linkcal.kinematics.urdf.chain_from_urdf` and
:func:`linkcal.kinematics.urdf.write_urdf`; ``import-urdf`` also asks the
identifiability report (thesis chapter 4) which parameters to hold, so that
the written chain file calibrates as it stands.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from linkcal.cli.args import non_negative_int, parse_number
from linkcal.errors import InputError

__all__ = ["register"]


def _six_numbers(text: str) -> np.ndarray:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 6:
        raise argparse.ArgumentTypeError(f"expected six comma-separated numbers X,Y,Z,ROLL,PITCH,YAW, got {len(parts)}")
    return np.array([parse_number(p) for p in parts])


def _command_import(args) -> int:
    from linkcal.cli.calibrate import check_writable
    from linkcal.identification.identifiability import identifiability_report
    from linkcal.kinematics.chainwriter import write_chain
    from linkcal.kinematics.frames import frame_parameter_names
    from linkcal.kinematics.urdf import chain_from_urdf

    out = check_writable(args.out)
    world = None
    if args.world_to_base is not None:
        world = args.world_to_base.copy()
        world[:3] *= 1e-3
        world[3:] = np.radians(world[3:])
    chain = chain_from_urdf(args.urdf, args.base, args.tip, parameters=args.parameters, world_to_base=world,
                            length_bound=args.length_bound_mm * 1e-3, angle_bound=np.radians(args.angle_bound_deg))
    # frames first (calibrate registers them), then the joint offsets: the proposal holds link corrections
    report = identifiability_report(chain, n_poses=args.poses, seed=args.seed,
                                    prefer_free=frame_parameter_names(chain) + chain.joint_offset_parameters())
    held = report.held_constant if args.hold == "proposed" else []
    chain = chain.with_held(held)
    header = (f"imported by linkcal import-urdf from {Path(args.urdf).name}: {args.base} to {args.tip}, "
              f"parameters: {args.parameters}\n"
              f"identifiability (full-pose rows, {report.n_poses} random configurations, seed {args.seed}): "
              f"rank {report.rank} of {len(chain.parameters)} parameters; "
              + (f"{len(held)} held as the report proposes" if held else "none held"))
    write_chain(chain, out, header=header)
    summary = {"chain": str(out), "joints": list(chain.joints), "closures": [c.name for c in chain.closures],
               "parameters": len(chain.parameters), "rank": report.rank, "held": list(held),
               "dependent_groups": report.dependent_groups}
    if args.json:
        print(json.dumps(summary, allow_nan=False))
        return 0
    print(f"{chain.name}: {chain.n_joints} joints ({', '.join(chain.joints)}), {len(chain.parameters)} parameters")
    if chain.closures:
        print("mimic joints: " + ", ".join(f"{c.name} = {c.multiplier:g} · {c.crank_joint}" for c in chain.closures))
    print(f"identifiable (rank, full-pose rows): {report.rank}; "
          + (f"held constant: {', '.join(held)}" if held else "no parameter held"))
    print(f"wrote {out}")
    return 0


def _command_export(args) -> int:
    from linkcal.cli.calibrate import check_writable
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.kinematics.urdf import write_urdf

    out = check_writable(args.out)
    chain = load_chain(args.chain)
    write_urdf(chain, out, robot_name=args.robot_name,
               header=f"written by linkcal export-urdf from {chain.source or chain.name}")
    if args.json:
        print(json.dumps({"urdf": str(out), "base_link": "world", "tip_link": "tool", "joints": list(chain.joints)}, allow_nan=False))
        return 0
    print(f"{chain.name}: wrote {out} (links world ... tool; joints {', '.join(chain.joints)})")
    return 0


def register(subparsers) -> None:
    """Add the ``import-urdf`` and ``export-urdf`` subcommands."""
    from linkcal.cli.args import int_range, positive_float
    from linkcal.kinematics.urdf import PARAMETERISATIONS

    imp = subparsers.add_parser(
        "import-urdf", help="the serial chain between two links of a URDF as a chain file",
        description="Read the chain from --base to --tip of a URDF (parsed by yourdfpy) and write it as a chain "
                    "file of URDF rows: joint names and limits from the URDF, nominal values from the origins, "
                    "fixed joints folded into the next origin, mimic joints as mimic closures, plus a world-to-base "
                    "and a tool transform of six parameters each. The identifiability report (full-pose rows) "
                    "proposes which parameters to hold; they are held in the file unless --hold none.")
    imp.add_argument("urdf", metavar="ROBOT.urdf")
    imp.add_argument("--base", required=True, metavar="LINK", help="the base link (the chain's frame 0)")
    imp.add_argument("--tip", required=True, metavar="LINK", help="the link the tool transform starts from")
    imp.add_argument("--out", required=True, metavar="CHAIN.yaml")
    imp.add_argument("--parameters", choices=PARAMETERISATIONS, default="correction",
                     help="which quantities become parameters: 'correction' (default) six correction parameters "
                          "after each joint's origin, starting at zero (regular at any origin); 'origin' the "
                          "origin's own x, y, z, roll, pitch, yaw (singular where a pitch is ±90 deg); "
                          "'base-tool' only the world-to-base and tool transforms")
    imp.add_argument("--world-to-base", type=_six_numbers, metavar="X,Y,Z,ROLL,PITCH,YAW",
                     help="nominal pose of the base link in the measuring instrument's frame, mm and deg "
                          "(URDF roll-pitch-yaw); default identity")
    imp.add_argument("--hold", choices=("proposed", "none"), default="proposed",
                     help="hold the parameters the identifiability report proposes (default) or none")
    imp.add_argument("--length-bound-mm", type=positive_float, default=10.0, metavar="MM",
                     help="allowed change of each length parameter in calibration (default 10 mm)")
    imp.add_argument("--angle-bound-deg", type=positive_float, default=float(np.degrees(0.1)), metavar="DEG",
                     help="allowed change of each angle parameter in calibration (default 5.73 deg = 0.1 rad)")
    imp.add_argument("--poses", type=int_range(1), default=120, metavar="N",
                     help="random configurations of the identifiability report (default 120)")
    imp.add_argument("--seed", type=non_negative_int, default=0, help="seed of those configurations (default 0)")
    imp.add_argument("--json", action="store_true", help="print one JSON object")
    imp.set_defaults(handler=_command_import)

    exp = subparsers.add_parser(
        "export-urdf", help="a chain file (calibrated ones included) as a URDF",
        description="Write the chain as a URDF whose forward kinematics equals the chain's: links 'world' "
                    "(the measuring frame), the base, one link per joint and 'tool'; DH rows become joints "
                    "about z. A parallelogram or mimic closure becomes a <mimic> joint; a general four-bar "
                    "cannot be written in URDF and is refused. Effort and velocity limits are not known to a "
                    "chain file and are written as 0.")
    exp.add_argument("chain", metavar="CHAIN.yaml", help="a chain file (format: data/README.md)")
    exp.add_argument("--out", required=True, metavar="ROBOT.urdf")
    exp.add_argument("--robot-name", metavar="NAME", help="the <robot name> (default: the chain's name)")
    exp.add_argument("--json", action="store_true", help="print one JSON object")
    exp.set_defaults(handler=_command_export)
