"""The ``linkcal`` command line.

Every subcommand prints a readable report, or one JSON object with
``--json``. Bad input ends with a one-line error on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .chainfile import load_chain
from .data import load_model
from .errors import InputError, LinkcalError
from .transforms import euler_zyx_from_transform

__all__ = ["main"]


def _add_chain_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--model", type=int, choices=(1, 2, 3, 4),
                        help="one of the thesis's four models (thesis Table 3.2)")
    source.add_argument("--chain", metavar="FILE", help="a chain YAML file (format: data/README.md)")


def _chain_from_args(args):
    return load_model(args.model) if args.chain is None else load_chain(args.chain)


def _parse_joints(text: str, chain, degrees: bool) -> np.ndarray:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != chain.n_joints:
        raise InputError(f"expected {chain.n_joints} comma-separated values "
                         f"({','.join(chain.joints)}), got {len(parts)}", "--joints")
    values = []
    for column, part in enumerate(parts, start=1):
        try:
            value = float(part)
        except ValueError:
            raise InputError(f"{part!r} is not a number", "--joints", column=column,
                             where=chain.joints[column - 1]) from None
        if not np.isfinite(value):
            raise InputError(f"{part!r} is not finite", "--joints", column=column,
                             where=chain.joints[column - 1])
        values.append(value)
    q = np.array(values)
    return np.radians(q) if degrees else q


def _command_pose(args) -> int:
    chain = _chain_from_args(args)
    q = _parse_joints(args.joints, chain, args.degrees)
    tool2world = chain.forward(q)[0]
    position_mm = tool2world[:3, 3] * 1e3
    euler_deg = np.degrees(euler_zyx_from_transform(tool2world))
    if args.json:
        print(json.dumps({
            "model": chain.name,
            "joints": dict(zip(chain.joints, q.tolist())),
            "joint_unit": "rad",
            "matrix": tool2world.tolist(),
            "matrix_unit": "m",
            "position_mm": position_mm.tolist(),
            "euler_zyx_deg": euler_deg.tolist(),
            "euler_convention": "R = Rot(z, rz) Rot(y, ry) Rot(x, rx); values are [rz, ry, rx]",
        }))
        return 0
    joints = ", ".join(f"{j} = {np.degrees(v):.4f} deg" for j, v in zip(chain.joints, q))
    print(f"{chain.name}: end-effector pose in the world (tracker) frame")
    print(f"joints:   {joints}")
    print("position: " + ", ".join(f"{axis} = {v:.3f} mm" for axis, v in zip("xyz", position_mm)))
    print("euler ZYX: " + ", ".join(f"{axis} = {v:.4f} deg" for axis, v in zip(("rz", "ry", "rx"), euler_deg)))
    print("matrix (m):")
    with np.printoptions(precision=6, suppress=True):
        print(tool2world)
    return 0


def _command_bench(args) -> int:
    from .bench import run_benchmarks

    records = run_benchmarks(n_poses=args.poses, seed=args.seed)
    if args.json:
        print(json.dumps([r.as_dict() for r in records], indent=1))
        return 0
    print(f"{'benchmark':<48} {'seconds':>11} {'baseline s':>11} {'speed-up':>9}")
    for r in records:
        ratio = f"{r.baseline_seconds / r.seconds:8.0f}x" if r.baseline_seconds else ""
        baseline = f"{r.baseline_seconds:11.6f}" if r.baseline_seconds else ""
        print(f"{r.name:<48} {r.seconds:11.6f} {baseline:>11} {ratio:>9}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="linkcal",
        description="Kinematic calibration of serial DH/MDH chains with planar four-bar closures, "
                    "and the companion book of a thesis on a 4-DOF wire-actuated parallel manipulator. "
                    "Lengths are metres and angles radians unless a flag says otherwise.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    pose = sub.add_parser(
        "pose", help="forward kinematics: end-effector pose for given joint values",
        description="Print the end-effector (tool) pose in the world (tracker) frame for one set of "
                    "joint values, with the model's nominal parameters.",
    )
    _add_chain_arguments(pose)
    pose.add_argument("--joints", required=True, metavar="Q1,Q2,...",
                      help="comma-separated joint values in the chain's joint order "
                           "(thesis models: J1,J2,J4,J5), radians unless --degrees")
    pose.add_argument("--degrees", action="store_true", help="--joints are in degrees")
    pose.add_argument("--json", action="store_true",
                      help='print one JSON object with "matrix" (4x4, m), "position_mm", "euler_zyx_deg"')
    pose.set_defaults(handler=_command_pose)

    bench = sub.add_parser(
        "bench", help="time the library's kernels beside naive baselines",
        description="Time the library's kernels (best of several repeats) beside a naive in-run "
                    "baseline and, where the thesis reports one, the thesis's time.",
    )
    bench.add_argument("--poses", type=int, default=120, help="poses per benchmark (default 120)")
    bench.add_argument("--seed", type=int, default=0, help="seed of the random configurations")
    bench.add_argument("--json", action="store_true",
                       help='one JSON list of records with "name", "seconds", "baseline_seconds", '
                            '"thesis_seconds"')
    bench.set_defaults(handler=_command_bench)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except LinkcalError as exc:
        print(f"linkcal: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
