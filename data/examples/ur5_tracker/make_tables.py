"""Write the example pose tables of the README's "Your own robot": a UR5 seen by a tracker far away.

    python data/examples/ur5_tracker/make_tables.py

writes ``table.csv`` (40 poses to calibrate on) and ``other.csv`` (40 other poses to verify on) beside
this file, and ``truth.json`` with what the tables were made from. The UR5 is the URDF of
``data/urdf/ur5_robot.urdf`` (base_link to tool0) at its nominal geometry; the tracker frame, the
marker and the joint offsets are drawn by :func:`linkcal.measurement.synthetic.tracker_truth` (tracker
1.5 to 3 m from the base, turned any way; a marker 50 to 150 mm from tool0; an encoder offset of 0.2
to 3 degrees on every joint) and the positions carry 0.2 mm of noise per axis
(:func:`linkcal.measurement.synthetic.measure_tracker`), all from one seeded Generator.
"""

import json
from pathlib import Path

import numpy as np

from linkcal import chain_from_urdf
from linkcal.measurement.poses import write_poses
from linkcal.measurement.synthetic import measure_tracker, tracker_truth

SEED = 2026
HERE = Path(__file__).resolve().parent
URDF = HERE.parents[1] / "urdf" / "ur5_robot.urdf"


def main() -> None:
    chain = chain_from_urdf(URDF, "base_link", "tool0")
    rng = np.random.default_rng(SEED)
    truth = tracker_truth(chain, rng)
    calibration, _ = measure_tracker(chain, truth, rng, 40, "position")
    verification, _ = measure_tracker(chain, truth, rng, 40, "position")
    write_poses(HERE / "table.csv", calibration, chain)
    write_poses(HERE / "other.csv", verification, chain)
    (HERE / "truth.json").write_text(json.dumps({
        "seed": SEED, "world_to_base_m": truth.world_to_base.round(9).tolist(),
        "marker_in_wrist_3_link_m": truth.tool[:3, 3].round(9).tolist(),
        "joint_offsets_deg": dict(zip(chain.joints, np.degrees(truth.joint_offsets).round(6).tolist())),
        "position_noise_mm": 0.2}, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
