"""The mask's two settings on the vision benchmarks' command lines, taken from dlo_detector_node's own
parameter specs (default, range, description), so a lab can choose them on its own validation images
with the bench scripts and set the node to what it chose (docs/vision.md)."""

from __future__ import annotations

import argparse

from remodel_vision.dlo_detector_node import PARAMS

MASK_PARAMETERS = {spec.name: spec for spec in PARAMS if spec.name in ("threshold", "min_blob_px")}


def _range(low: float | None, high: float | None) -> str:
    return " to ".join(f"{v:,.0f}" if float(v).is_integer() else f"{v:g}" for v in (low, high) if v is not None)


def add_mask_arguments(parser: argparse.ArgumentParser) -> None:
    for spec in MASK_PARAMETERS.values():
        parser.add_argument(
            "--" + spec.name.replace("_", "-"),
            type=type(spec.default),
            default=spec.default,
            help=f"{spec.description}: dlo_detector_node's {spec.name}, {_range(spec.min_value, spec.max_value)} "
            f"(default {spec.default})",
        )


def check_mask_settings(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse what the node would refuse (exits through ``parser.error``, as argparse does)."""
    for spec in MASK_PARAMETERS.values():
        value = getattr(args, spec.name)
        if (spec.min_value is not None and value < spec.min_value) or (
            spec.max_value is not None and value > spec.max_value
        ):
            parser.error(f"--{spec.name.replace('_', '-')} {value}: needs {_range(spec.min_value, spec.max_value)}")
