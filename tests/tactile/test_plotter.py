"""The plotter draws what the deliverable describes: dots sized by voltage, a red fit, green centroids."""

from __future__ import annotations

import array
import threading
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from remodel_tactile.errors import FingerSelectionError, NoFingerFoundError
from remodel_tactile.plotter import choose_finger, choose_mode, parse_args, run_plotter
from remodel_tactile.plotting import LINE, MAP, ShapeOverlay, TrueWire, draw_tactile_map
from remodel_tactile.wire_fit import SeedWireEstimator

from remodel_msgs.msg import Centroids, FirstOrderParams, SecondOrderParams, TactileSensorData


def render(**kwargs) -> np.ndarray:
    fig, ax = plt.subplots(figsize=(4, 4), dpi=80)
    draw_tactile_map(ax, **kwargs)
    ax.get_legend().remove()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
    plt.close(fig)
    return image


def mask(image: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    return np.all(np.abs(image - np.array(rgb)) < tol, axis=-1)


def frame_with_wire_on_row(row: int) -> np.ndarray:
    grid = np.zeros((5, 5))
    grid[row] = 0.8
    return grid.reshape(-1)


def test_map_alone_has_dots_but_no_fit():
    image = render(volts=frame_with_wire_on_row(1), mode=MAP)
    assert mask(image, (64, 64, 64)).sum() > 200  # grey dots
    assert mask(image, (255, 0, 0)).sum() == 0


def test_line_mode_draws_a_red_line_through_the_centroids():
    volts = frame_with_wire_on_row(1)
    fit = SeedWireEstimator().estimate(volts)
    overlay = ShapeOverlay(
        True,
        int(fit.main_direction),
        fit.m,
        fit.n,
        centroid_x_mm=tuple(fit.centroid_x_mm),
        centroid_y_mm=tuple(fit.centroid_y_mm),
    )
    image = render(volts=volts, mode=LINE, overlay=overlay, truth=TrueWire(-6.0, 0.0))
    red = mask(image, (255, 0, 0), 60)
    green = mask(image, (50, 205, 50), 60)
    assert red.sum() > 100 and green.sum() > 50
    # The line is horizontal: its red pixels sit in a narrow band of rows, above the pad centre.
    rows = np.nonzero(red.any(axis=1))[0]
    assert rows.max() - rows.min() < 12
    assert rows.mean() < image.shape[0] / 2
    assert mask(image, (31, 119, 180), 50).sum() > 30  # the true wire, blue


def test_dots_grow_with_voltage():
    small = mask(render(volts=np.full(25, 0.05), mode=MAP), (64, 64, 64)).sum()
    large = mask(render(volts=np.full(25, 0.8), mode=MAP), (64, 64, 64)).sum()
    assert large > 3 * small


def test_choices_follow_the_deliverable():
    found = {"dev_ttyUSB0:F001": "/a", "dev_ttyUSB0:F002": "/b"}
    assert choose_finger(found, "F002", False) == ("F002", "/b")
    with pytest.raises(FingerSelectionError, match="--finger"):
        choose_finger(found, "", False)
    with pytest.raises(NoFingerFoundError):
        choose_finger({}, "", False)
    assert choose_mode("", wire_params=False, interactive=False) == MAP
    assert choose_mode("parabola", wire_params=True, interactive=False) == "parabola"
    assert choose_mode("", wire_params=True, interactive=False) == LINE


def test_plotter_writes_a_png_from_live_topics(tmp_path: Path):
    """The plotter in its own context discovers a publishing finger and its fit, then writes the map."""
    pub_context = Context()
    rclpy.init(context=pub_context)
    node = Node("fake_pipeline", context=pub_context)
    volts = frame_with_wire_on_row(2).astype(np.float32)
    fit = SeedWireEstimator().estimate(volts)
    tactile = node.create_publisher(TactileSensorData, "TactileData_dev_ttyUSB0_F003", 10)
    first = node.create_publisher(FirstOrderParams, "first_order_params_F003", 10)
    second = node.create_publisher(SecondOrderParams, "second_order_params_F003", 10)
    cents = node.create_publisher(Centroids, "centroids_F003", 10)

    def publish() -> None:
        tactile.publish(
            TactileSensorData(
                port="/dev/ttyUSB0", finger_id="F003", rows=5, cols=5, voltages=array.array("f", volts.tobytes())
            )
        )
        first.publish(FirstOrderParams(finger_id="F003", in_contact=True, m=fit.m, n=fit.n))
        second.publish(SecondOrderParams(finger_id="F003", in_contact=True, c=fit.c))
        cents.publish(
            Centroids(
                finger_id="F003", in_contact=True, x_mm=fit.centroid_x_mm.tolist(), y_mm=fit.centroid_y_mm.tolist()
            )
        )

    node.create_timer(0.05, publish)
    executor = SingleThreadedExecutor(context=pub_context)
    executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(0.05) for _ in iter(stop.is_set, True)])
    spinner.start()
    plot_context = Context()
    rclpy.init(context=plot_context)
    try:
        out = tmp_path / "map.png"
        args = parse_args(
            ["plotter", "--finger", "F003", "--mode", "line", "--output", str(out), "--no-input", "--timeout", "15"]
        )
        assert run_plotter(args, plot_context) == str(out)
        image = plt.imread(out)[..., :3]
        assert (np.all(np.abs(image - [1, 0, 0]) < 0.25, axis=-1)).sum() > 100  # the red fit is in the file
    finally:
        stop.set()
        spinner.join()
        node.destroy_node()
        rclpy.try_shutdown(context=plot_context)
        rclpy.try_shutdown(context=pub_context)


def test_bad_options_are_refused():
    with pytest.raises(SystemExit):
        parse_args(["plotter", "--output", "map.bmp"])
