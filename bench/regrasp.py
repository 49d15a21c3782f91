"""Grasp / re-grasp accuracy of the whole simulated cell (the deliverable's Figure 25), and where the error comes from.

Runs grasp_demo's experiment (eight processes over DDS, devices on ptys,
the camera pose from the marker, the network and graph walk, the planner,
the tactile correction) for ``--trials`` trials, then again for
``--ablation-trials`` trials with each error source switched off in turn:
camera noise, tactile noise, and the first grasp's random offsets.

Errors are the simulator's truth: where the cable really lies on the pad
(|n| in mm, |atan m| in rad) at the first grasp and after the corrections. The
finger's own measurements of the same are given as ``measured_*``. A trial
succeeds when the coordinator ends holding the cable within its tolerances
(0.5 mm, 0.02 rad).

``--world physics`` (the default) runs the cell on the physics engine (sim_serial.physics_cell: the
cable an elastic rod the jaws push, squeeze and drag); ``--world geometric`` on the fixed cable.
The JSON line adds ``world`` and ``real_time_factor`` (simulated over wall time, across the trials).

``--cable`` picks the cable (figure_25, 2.5 mm; the deliverable's wire_3, 3.5 mm, and wire_4, 1 mm).
The JSON's ``cable_off_supports`` counts the trials that ended with the cable pulled off its supports.

``--finger PRESET`` runs the cell with that finger physics (calibrated on 400 rig poses of it, as a lab
calibrates its own finger); the mechanical presets make their own noise, so the tactile-noise ablation
changes nothing there.

Prints a summary, then one JSON line.
    python bench/regrasp.py [--trials 100] [--ablation-trials 20] [--finger profile|thin_layer|...]
                            [--world physics|geometric] [--cable figure_25|wire_3|wire_4]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from remodel_bringup.grasp_demo import DELIVERABLE, build_parser, run
from sim_serial.cables import CABLES
from sim_serial.finger_mechanics import FINGER_MODELS

KEYS = {
    "first_pos_err_mean_mm": "true_first_pos_err_mean_mm",
    "first_pos_err_std_mm": "true_first_pos_err_std_mm",
    "first_ang_err_mean_rad": "true_first_ang_err_mean_rad",
    "first_ang_err_std_rad": "true_first_ang_err_std_rad",
    "final_pos_err_mean_mm": "true_final_pos_err_mean_mm",
    "final_pos_err_std_mm": "true_final_pos_err_std_mm",
    "final_ang_err_mean_rad": "true_final_ang_err_mean_rad",
    "final_ang_err_std_rad": "true_final_ang_err_std_rad",
}


def experiment(name: str, trials: int, seed: int, extra: list[str], output_dir: Path) -> dict[str, float]:
    out = output_dir / name  # the CSV, plots and node logs of each run stay there
    args = build_parser().parse_args(
        ["--trials", str(trials), "--seed", str(seed), "--output-dir", str(out), "--no-record", *extra]
    )
    figures = run(args)
    result = {key: round(figures[source], 4) for key, source in KEYS.items()}
    for stage in ("first", "final"):
        for kind, unit in (("pos", "mm"), ("ang", "rad")):
            result[f"measured_{stage}_{kind}_err_mean_{unit}"] = round(figures[f"{stage}_{kind}_err_mean_{unit}"], 4)
    result.update(
        trials=trials,
        success_rate=round(figures["success_rate"], 4),
        regrasps_mean=round(figures["regrasps_mean"], 3),
        diameter_mean_mm=round(figures["diameter_mean_mm"], 4),
        cable_off_supports=int(figures["cable_off_supports"]),
        wall_s=round(figures["wall_s"], 1),
        real_time_factor=round(figures["real_time_factor"], 3),
    )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--ablation-trials", type=int, default=20, help="trials per ablation (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output-dir", default="out/bench_regrasp", help="where each run's CSV, plots and logs go")
    parser.add_argument("--finger", default="profile", choices=FINGER_MODELS, help="the sensing finger's physics")
    parser.add_argument("--calibration-poses", type=int, default=400, help="rig poses of the tactile calibration")
    parser.add_argument(
        "--world", default="physics", choices=("physics", "geometric"), help="the simulated world (default physics)"
    )
    parser.add_argument("--cable", default="figure_25", choices=tuple(CABLES), help="the cable (sim_serial.cables)")
    args = parser.parse_args()
    output_dir = Path(args.output_dir) / args.world / args.finger / args.cable
    finger = [
        *("--finger-model", args.finger, "--calibration-poses", str(args.calibration_poses)),
        *("--world", args.world, "--cable", args.cable),
    ]

    start = time.monotonic()
    main_run = experiment("all_error_sources", args.trials, args.seed, finger, output_dir)
    ablations = {}
    if args.ablation_trials > 0:
        for name, extra in (
            ("no_camera_noise", ["--camera-noise-std", "0"]),
            ("no_tactile_noise", ["--tactile-noise-fraction", "0"]),
            ("no_offsets", ["--first-grasp-offset-mm", "0", "--first-grasp-offset-rad", "0"]),
        ):
            ablations[name] = experiment(name, args.ablation_trials, args.seed + 1, [*finger, *extra], output_dir)

    print()
    print(
        f"Grasp / re-grasp over {args.trials} trials, finger model '{args.finger}' "
        "(true errors, mean +- std; deliverable D5.2 beside)"
    )
    row = "{:<24}{:>18}{:>18}{:>18}{:>18}{:>10}{:>10}"
    print(row.format("", "first |n| mm", "first |atan m|", "final |n| mm", "final |atan m|", "success", "regrasps"))

    def line(name: str, r: dict[str, float]) -> str:
        def pm(key: str, unit: str) -> str:
            return f"{r[f'{key}_mean_{unit}']:.3f} +- {r[f'{key}_std_{unit}']:.3f}"

        return row.format(
            name,
            pm("first_pos_err", "mm"),
            pm("first_ang_err", "rad"),
            pm("final_pos_err", "mm"),
            pm("final_ang_err", "rad"),
            f"{r['success_rate']:.0%}",
            f"{r['regrasps_mean']:.2f}",
        )

    print(line("all error sources", main_run))
    for name, r in ablations.items():
        print(line(name.replace("_", " "), r))
    d = DELIVERABLE
    print(row.format("deliverable D5.2", *(f"{m} +- {s}" for m, s in d.values()), "", ""))
    machine = f"{platform.machine()} {platform.python_version()}"
    print(
        f"world: {args.world}"
        + (f", real-time factor {main_run['real_time_factor']:.2f}" if args.world == "physics" else "")
    )
    figures = {
        "finger": args.finger,
        "world": args.world,
        "cable": args.cable,
        **main_run,
        "ablations": ablations,
        "machine": machine,
    }
    figures["bench_wall_s"] = round(time.monotonic() - start, 1)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
