"""A lab's first real robot, out of the box (issue 21): URDF, pose table, ``calibrate`` with no other flag.

The robots are the UR5 and Panda URDFs committed in ``data/urdf``, imported by ``linkcal import-urdf``
with its defaults. A campaign (``linkcal.measurement.synthetic``) puts the tracker 1.5 to 3 m from
the base, turned any way, a marker 50 to 150 mm from the tip (for full poses a tool frame, at pitch
exactly ±90 degrees in some cases), an encoder offset of 0.2 to 3 degrees on every joint, and noise of
0.2 mm per axis (0.1 degree per axis for orientations), 40 poses to calibrate and 40 to verify.

The noise floor is the RMS distance (and angle) between the noisy verification poses and the true
robot's poses at the same joints: no model can do better on those poses. A model fitted with p free
parameters on m residuals is expected to reach sqrt(1 + p/m) of it (about 1.07 to 1.11 here), so the
15 % of the issue leaves little room: a start outside the reach of the fit or a parameter on a bound
misses it by factors of ten (at ae5fbdd: 190 mm and 27 parameters on their bounds).
"""

import json

import numpy as np
import pytest

from linkcal.calibration.pose_errors import pose_error_distance_angle_rms
from linkcal.cli import main
from linkcal.kinematics.chainfile import load_chain
from linkcal.measurement.poses import write_poses
from linkcal.measurement.synthetic import measure_tracker, tracker_truth
from linkcal.thesis.models import DATA_DIR

URDF = DATA_DIR / "urdf"
ROBOTS = {"ur5": ("ur5_robot.urdf", "base_link", "tool0"), "panda": ("panda.urdf", "panda_link0", "panda_hand")}
#: the issue's criterion: verification RMS within 15 % of the true model's on the same noisy poses
FLOOR_MARGIN = 1.15


def strict_json(text):
    def refuse(constant):
        raise ValueError(f"non-finite JSON constant {constant}")
    return json.loads(text, parse_constant=refuse)


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """The chain files ``import-urdf`` writes with its defaults."""
    folder = tmp_path_factory.mktemp("urdf")
    out = {}
    for name, (urdf, base, tip) in ROBOTS.items():
        path = folder / f"{name}.yaml"
        assert main(["import-urdf", str(URDF / urdf), "--base", base, "--tip", tip, "--out", str(path)]) == 0
        out[name] = path
    return out


def campaign(chain, seed, measurement, tool_pitch, folder):
    """Calibration and verification tables of one synthetic campaign, and the noise floor (mm, deg)."""
    rng = np.random.default_rng(seed)
    truth = tracker_truth(chain, rng, tool_pitch=tool_pitch)
    calibration, _ = measure_tracker(chain, truth, rng, 40, measurement)
    verification, exact = measure_tracker(chain, truth, rng, 40, measurement)
    distance, angle = pose_error_distance_angle_rms(verification.tool2world, exact.tool2world,
                                                    orientation=measurement == "pose")
    tables = []
    for name, poses in (("table", calibration), ("other", verification)):
        tables.append(write_poses(folder / f"{name}.csv", poses, chain))
    return tables, distance * 1e3, None if angle is None else np.degrees(angle)


#: (verification RMS, floor) of every case, for the pooled criterion
RATIOS = []
CASES = [("ur5", 1, "position", None), ("ur5", 2, "pose", np.pi / 2), ("ur5", 3, "pose", -np.pi / 2),
         ("panda", 4, "position", None), ("panda", 5, "pose", -np.pi / 2), ("panda", 6, "pose", np.pi / 2)]


@pytest.mark.parametrize("robot, seed, measurement, tool_pitch", CASES)
def test_first_robot_ends_at_the_noise_floor_with_the_defaults(capsys, tmp_path, imported, robot, seed,
                                                               measurement, tool_pitch):
    chain = load_chain(imported[robot])
    (table, other), floor_mm, floor_deg = campaign(chain, seed, measurement, tool_pitch, tmp_path)
    code, out, err = cli(capsys, "calibrate", "--chain", imported[robot], "--poses", table, "--verify", other,
                         "--json")
    assert code == 0, err
    report = strict_json(out)
    assert report["at_bound"] == [] and "bound" not in err
    verification = report["rms"]["verification"]
    # a model fitted with p parameters on m residuals reaches sqrt(1 + p/m) of the floor on average
    fitted_floor = np.sqrt(1 + report["n_free"] / report["n_residuals"])
    assert verification["distance_mm"] < FLOOR_MARGIN * fitted_floor * floor_mm, (verification, floor_mm)
    RATIOS.append((verification["distance_mm"], floor_mm))
    assert report["registration"]["distance_mm_before"] > 1000 * floor_mm  # the tracker is far away
    assert report["rms"]["verification_initial"]["distance_mm"] > 10 * floor_mm  # registered, not calibrated
    if measurement == "pose":
        assert verification["distance_mm"] < FLOOR_MARGIN * floor_mm, (verification, floor_mm)
        assert verification["angle_deg"] < FLOOR_MARGIN * floor_deg, (verification, floor_deg)
    assert report["registered"] and set(report["registration"]["frames"]) == {"world_to_base", "tool"}
    assert report["registration"]["frames"]["world_to_base"]["moved_mm"] > 1400


def test_the_cases_together_end_within_15_percent_of_the_noise_floor():
    """Pooled over the cases above (pytest runs them first, in file order): sqrt(mean RMS²) within 15 %
    of the pooled floor. Each full-pose case meets 15 % on its own; a position case, with 27 parameters
    on 120 residuals, only within 15 % of sqrt(1 + p/m) times the floor (seeds scatter ±7 %)."""
    assert len(RATIOS) == len(CASES)
    achieved, floor = np.array(RATIOS).T
    assert np.sqrt(np.mean(achieved**2)) < FLOOR_MARGIN * np.sqrt(np.mean(floor**2))


def test_the_text_output_says_what_registration_did_and_speaks_no_thesis(capsys, tmp_path, imported):
    chain = load_chain(imported["ur5"])
    (table, other), _, _ = campaign(chain, 7, "pose", np.pi / 2, tmp_path)
    code, out, err = cli(capsys, "calibrate", "--chain", imported["ur5"], "--poses", table, "--verify", other)
    assert code == 0, err
    assert "registration (closed form, before the fit): world-to-base at" in out and "turned" in out
    assert "identifiability judged at the registered frames" in out
    assert "rotation weight" in out and "--weight auto, the default" in out
    assert "thesis" not in out.lower()


def test_without_registration_the_far_tracker_is_out_of_reach(capsys, tmp_path, imported):
    """--no-register keeps the old behaviour: the fit starts at the file's frames and cannot get there;
    the at-bound parameters print "at bound" and the warning names the remedy."""
    chain = load_chain(imported["ur5"])
    (table, other), floor_mm, _ = campaign(chain, 8, "position", None, tmp_path)
    code, out, err = cli(capsys, "calibrate", "--chain", imported["ur5"], "--poses", table, "--verify", other,
                         "--no-register", "--json")
    assert code == 0
    report = strict_json(out)
    assert report["rms"]["verification"]["distance_mm"] > 100 * floor_mm and report["at_bound"]
    stuck = [row for row in report["parameters"] if row["at_bound"]]
    assert stuck and all(row["std"] is None for row in stuck)
    assert "drop --no-register" in err
    code, out, err = cli(capsys, "calibrate", "--chain", imported["ur5"], "--poses", table, "--no-register")
    line = next(line for line in out.splitlines() if line.split() and line.split()[0] == stuck[0]["name"])
    assert line.rstrip().endswith("at bound")
