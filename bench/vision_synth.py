"""Grasp frame and camera pose on new synthetic scenes, through the whole vision chain.

Grasp: on --scenes renders of the deliverable's set-up (one cable suspended
at a known distance in front of a drip-painting print), the shipped network's
mask, the superpixel graph walk and the spline give the grasp frame; errors
against the renderer's truth: grasp point (pixels, and millimetres at the
known distance) and grasp axis (degrees). Camera pose: the marker on the
finger seen from --arm-poses arm poses, --frames frames each (new noise
every frame). The camera pose as camera_pose_node computes it: one PnP over
the marker corners of every frame, their world positions from the arm's
kinematics (equation (1) over all views at once); for comparison, per-frame
PnP (the ambiguity settled by a rough prior: the installed camera pose known
to 10 degrees) with equation (1) per frame, averaged. Errors (mm, degrees)
over --estimates independent estimates. Stereo: on --stereo-scenes scenes
whose supports lie up to 8 cm nearer or farther than the known distance, the
grasp point in 3D from one camera (at the known distance) and from two (a
second camera 0.12 m above, both images through the network, the point
triangulated). Prints a summary, then one JSON line.

    python bench/vision_synth.py [--scenes 200]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time

import cv2
import numpy as np
from mask_settings import add_mask_arguments, check_mask_settings
from remodel_common.progress import ProgressBar
from remodel_vision.ariadne import DetectedCable, detect_cables
from remodel_vision.cable_model import GraspFrameImage, grasp_frame_in_image
from remodel_vision.errors import NoCableError
from remodel_vision.marker_pose import (
    MarkerNotFoundError,
    average_transforms,
    camera_from_world_points,
    camera_in_world,
    detect_marker,
    invert_transform,
    transform_error,
)
from remodel_vision.segmentation import DEFAULT_WEIGHTS, CableSegmenter
from remodel_vision.stereo import StereoError, StereoRig, grasp_pose_stereo, stereo_camera_above
from sim_serial.synthetic import (
    SceneSpec,
    marker_object_points,
    marker_transform,
    point_on_cable_at_pixel,
    render_scene,
    render_stereo_pair,
)


def rotation(rvec: list[float]) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))[0]


def nearest_grasp_frame(cables: list[DetectedCable], truth_px: np.ndarray) -> GraspFrameImage:
    """The cable the renderer placed: of the detected ones, the grasp frame nearest its grasp point."""
    frames = [grasp_frame_in_image(c.spline) for c in cables]
    return min(frames, key=lambda f: float(np.hypot(*(f.origin_px - truth_px))))


def grasp_errors(scenes: int, rng: np.random.Generator, segmenter: CableSegmenter) -> dict[str, float]:
    spec = SceneSpec(cables=1, background="drip", diameter_m=(0.003, 0.008))
    px, mm, deg, missed = [], [], [], 0
    bar = ProgressBar("grasp scenes", scenes)
    for k in range(scenes):
        bar.update(k)
        scene = render_scene(spec, rng)
        try:
            cables = detect_cables(segmenter.mask(scene.image))
        except NoCableError:
            missed += 1
            continue
        truth = scene.grasp
        frame = nearest_grasp_frame(cables, truth.origin_px)
        px.append(float(np.hypot(*(frame.origin_px - truth.origin_px))))
        predicted = scene.camera.back_project(frame.origin_px, spec.distance_m)
        mm.append(float(np.linalg.norm(predicted - scene.grasp_point_camera_m)) * 1000)
        cos = float(np.clip(frame.x_axis @ truth.x_axis, -1, 1))
        deg.append(math.degrees(math.acos(cos)))
        if (k + 1) % 50 == 0:
            print(f"  grasp: {k + 1}/{scenes} scenes", flush=True)
    bar.update(scenes)
    return {
        "grasp_scenes": scenes,
        "grasp_missed": missed,
        "grasp_point_err_px_median": round(float(np.median(px)), 3),
        "grasp_point_err_px_p90": round(float(np.percentile(px, 90)), 3),
        "grasp_point_err_mm_median": round(float(np.median(mm)), 3),
        "grasp_axis_err_deg_median": round(float(np.median(deg)), 3),
        "grasp_axis_err_deg_p90": round(float(np.percentile(deg, 90)), 3),
    }


def stereo_errors(scenes: int, rng: np.random.Generator, segmenter: CableSegmenter) -> dict[str, float]:
    """Grasp point in 3D with supports up to 8 cm off the known distance: one camera versus two."""
    spec = SceneSpec(cables=1, background="drip", diameter_m=(0.003, 0.008), depth_spread_m=0.08)
    transform = stereo_camera_above(0.12, spec.distance_m)
    rig = StereoRig(spec.camera, spec.camera, transform)
    mono_mm, stereo_mm, failed = [], [], 0
    bar = ProgressBar("stereo scenes", scenes)
    for k in range(scenes):
        bar.update(k)
        left, right = render_stereo_pair(spec, rng, transform)
        try:
            cables = detect_cables(segmenter.mask(left.image))
            right_cables = detect_cables(segmenter.mask(right.image))
        except NoCableError:
            failed += 1
            continue
        frame = nearest_grasp_frame(cables, left.grasp.origin_px)
        truth = point_on_cable_at_pixel(left.centrelines_px[0], left.points_camera_m[0], frame.origin_px)
        mono = left.camera.back_project(frame.origin_px, spec.distance_m)
        mono_mm.append(float(np.linalg.norm(mono - truth)) * 1000)
        for cable in right_cables:
            try:
                grasp = grasp_pose_stereo(frame, cable.spline, rig)
            except StereoError:
                continue
            stereo_mm.append(float(np.linalg.norm(grasp.position_m - truth)) * 1000)
            break
        else:
            failed += 1
    bar.update(scenes)
    return {
        "stereo_scenes": scenes,
        "stereo_failed": failed,
        "stereo_depth_err_mm_median": round(float(np.median(stereo_mm)), 3),
        "stereo_depth_err_mm_p90": round(float(np.percentile(stereo_mm, 90)), 3),
        "mono_depth_err_mm_median": round(float(np.median(mono_mm)), 3),
    }


def camera_pose_errors(estimates: int, arm_poses: int, frames: int, rng: np.random.Generator) -> dict[str, float]:
    spec = SceneSpec(cables=1, background="drip", marker=True)
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3] = rotation([math.pi / 2 + 0.1, 0.0, 0.2])
    camera_to_world[:3, 3] = [0.9, -0.4, 0.5]
    guess = camera_to_world.copy()  # where the camera was installed, known to about 10 degrees
    guess[:3, :3] = camera_to_world[:3, :3] @ rotation([0.12, -0.08, 0.1])
    t_err, r_err, frame_t, frame_r, avg_t, avg_r, missed = [], [], [], [], [], [], 0
    corners_3d = marker_object_points(spec.marker_size_m)
    bar = ProgressBar("camera pose estimates", estimates)
    for k in range(estimates):
        bar.update(k)
        per_frame, world_points, pixels = [], [], []
        for _ in range(arm_poses):
            marker_to_camera = marker_transform(rng, spec.distance_m)  # the arm puts the finger here
            marker_to_world = camera_to_world @ marker_to_camera  # what forward kinematics reports
            prior = (invert_transform(guess) @ marker_to_world)[:3, :3]
            for _ in range(frames):
                scene = render_scene(spec, rng, marker_to_camera)
                try:
                    obs = detect_marker(
                        scene.image, scene.camera, spec.marker_id, spec.marker_size_m, prior_rotation=prior
                    )
                except MarkerNotFoundError:
                    missed += 1
                    continue
                estimate = camera_in_world(marker_to_world, obs.transform_marker_to_camera)
                per_frame.append(estimate)
                world_points.append(corners_3d @ marker_to_world[:3, :3].T + marker_to_world[:3, 3])
                pixels.append(obs.corners_px)
                ft, fr = transform_error(estimate, camera_to_world)
                frame_t.append(ft)
                frame_r.append(fr)
        te, re = transform_error(average_transforms(per_frame), camera_to_world)
        avg_t.append(te)
        avg_r.append(re)
        joint, _rms = camera_from_world_points(np.concatenate(world_points), np.concatenate(pixels), spec.camera)
        te, re = transform_error(joint, camera_to_world)
        t_err.append(te)
        r_err.append(re)
    bar.update(estimates)
    return {
        "camera_pose_estimates": estimates,
        "camera_pose_frames_each": arm_poses * frames,
        "marker_missed": missed,
        "camera_pose_err_mm_median": round(float(np.median(t_err)) * 1000, 3),
        "camera_pose_err_deg_median": round(math.degrees(float(np.median(r_err))), 4),
        "camera_pose_averaged_err_mm_median": round(float(np.median(avg_t)) * 1000, 3),
        "camera_pose_averaged_err_deg_median": round(math.degrees(float(np.median(avg_r))), 4),
        "camera_pose_single_frame_err_mm_median": round(float(np.median(frame_t)) * 1000, 3),
        "camera_pose_single_frame_err_deg_median": round(math.degrees(float(np.median(frame_r))), 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=200)
    parser.add_argument(
        "--estimates", type=int, default=20, help="independent camera pose estimates (their median is reported)"
    )
    parser.add_argument("--stereo-scenes", type=int, default=50)
    parser.add_argument("--arm-poses", type=int, default=4)
    parser.add_argument("--frames", type=int, default=5)
    parser.add_argument("--seed", type=int, default=777, help="not the training seed: these scenes are new")
    parser.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="network weights (default: the shipped ones)")
    add_mask_arguments(parser)
    args = parser.parse_args()
    check_mask_settings(parser, args)
    rng = np.random.default_rng(args.seed)
    start = time.monotonic()
    results: dict[str, float] = {"threshold": args.threshold, "min_blob_px": args.min_blob_px}
    segmenter = CableSegmenter(args.weights, threshold=args.threshold, min_blob_px=args.min_blob_px)
    results.update(grasp_errors(args.scenes, rng, segmenter))
    print(
        f"grasp frame on {args.scenes} scenes ({results['grasp_missed']} without a cable found): point "
        f"{results['grasp_point_err_px_median']:.2f} px / {results['grasp_point_err_mm_median']:.2f} mm median "
        f"(p90 {results['grasp_point_err_px_p90']:.2f} px), axis {results['grasp_axis_err_deg_median']:.2f} deg "
        f"median (p90 {results['grasp_axis_err_deg_p90']:.2f})"
    )
    results.update(stereo_errors(args.stereo_scenes, rng, segmenter))
    print(
        f"stereo (second camera 0.12 m above, supports up to 8 cm off the known distance), {args.stereo_scenes} "
        f"scenes, {results['stereo_failed']} without a match: grasp point (same image point, 3D) "
        f"{results['stereo_depth_err_mm_median']:.2f} mm median (p90 {results['stereo_depth_err_mm_p90']:.2f}) "
        f"against {results['mono_depth_err_mm_median']:.2f} mm at the known distance"
    )
    results.update(camera_pose_errors(args.estimates, args.arm_poses, args.frames, rng))
    print(
        f"camera pose from the marker, {args.arm_poses} arm poses x {args.frames} frames, one PnP over all "
        f"corners, {args.estimates} estimates: {results['camera_pose_err_mm_median']:.2f} mm, "
        f"{results['camera_pose_err_deg_median']:.3f} deg median (per-frame poses averaged: "
        f"{results['camera_pose_averaged_err_mm_median']:.2f} mm, "
        f"{results['camera_pose_averaged_err_deg_median']:.3f} deg; single frames: "
        f"{results['camera_pose_single_frame_err_mm_median']:.2f} mm, "
        f"{results['camera_pose_single_frame_err_deg_median']:.3f} deg; markers missed {results['marker_missed']})"
    )
    print(f"machine: {platform.machine()}, CPython {platform.python_version()}, {time.monotonic() - start:.0f} s")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
