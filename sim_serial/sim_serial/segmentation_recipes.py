"""Training recipes: the stages that build a segmentation network, so one command rebuilds it.

A recipe is a list of stages, each a set of ``train_segmentation`` flags; every stage after the first
starts from the one before (``--init-weights``). ``train_segmentation --recipe shipped --real-data D
--output OUT.pt`` runs them in order, writes each stage's weights and record into a work folder, and
copies the last stage to ``OUT.pt`` with a record that names the recipe. A stage whose weights are in
the work folder already, with a record of the same flags, is reused, so an interrupted rebuild picks up
at the stage it was in.

A recipe can also be a JSON file: ``{"name": ..., "description": ..., "stages": [{"name": ...,
"arguments": ["--iterations", "3000", ...]}, ...]}``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .errors import InvalidValueError

# Flags that belong to the machine or to the data's place, not to the recipe: the user gives them once,
# every stage gets them. The rest (iterations, learning rate, scenes, ...) are the recipe's.
MACHINE_FLAGS = ("--real-data", "--threads", "--device", "--precision")
# Flags the runner sets itself for each stage.
RUNNER_FLAGS = ("--output", "--init-weights")


@dataclass(frozen=True)
class Stage:
    """One run of train_segmentation: its name and its flags (no --output, --init-weights, --real-data)."""

    name: str
    arguments: tuple[str, ...]


@dataclass(frozen=True)
class Recipe:
    name: str
    description: str
    stages: tuple[Stage, ...]


_REAL = ("--full-resolution",)
_RANDOMISED = ("--scenes", "randomised", "--augment", "strong", "--photo-backgrounds", "fetch", "--synthetic", "800")

# The stages of CableNet v2, the weights remodel_vision/data/cable_seg.pt held from session 16 to 25, in
# the order they were trained (each stage's record, with the one before inside it, was in cable_seg.json;
# git history has the file): about 3 h 20 min on machine A's
# 2 cores (stage times 29, 11, 17, 13, 13, 14, 22 and 25 minutes). Stages 1 to 3 mirrored
# cables_dataset's crops (`--no-mirror` with no names), as they were run; stages 1 to 4 were trained
# before a fifth of the crops were put against an image edge, which today's code always does, so a
# rebuild follows the recipe but is not bit for bit the shipped file.
CABLENET_V2 = Recipe(
    name="cablenet_v2",
    description="CableNet from scratch in eight stages, the shipped weights of sessions 16 to 25 (docs/vision.md)",
    stages=(
        Stage("half_size", ("--iterations", "6000", "--no-mirror", "--seed", "0")),
        Stage("real_heavy", ("--iterations", "2500", "--lr", "1e-3", "--real-fraction", "0.75", "--no-mirror")),
        Stage(
            "full_resolution",
            (*_REAL, "--iterations", "4000", "--lr", "1e-3", "--real-fraction", "0.75", "--no-mirror"),
        ),
        Stage("full_resolution_2", (*_REAL, "--iterations", "3000", "--lr", "1e-3", "--real-fraction", "0.75")),
        Stage("full_resolution_3", (*_REAL, "--iterations", "3000", "--lr", "7e-4", "--real-fraction", "0.8")),
        Stage("full_resolution_4", (*_REAL, "--iterations", "3000", "--lr", "5e-4", "--real-fraction", "0.8")),
        # Session 16 (issue 15): the randomised domain (thick, shaded, bundled cables, hard negatives,
        # photographs, camera effects, quarter turns), then a stage heavier on the real photographs.
        Stage(
            "randomised",
            (*_REAL, *_RANDOMISED, "--iterations", "6000", "--lr", "7e-4", "--real-fraction", "0.65", "--seed", "7"),
        ),
        Stage(
            "randomised_real_heavy",
            (*_REAL, *_RANDOMISED, "--iterations", "3000", "--lr", "4e-4", "--real-fraction", "0.8", "--seed", "8"),
        ),
    ),
)

# The stages of the weights in remodel_vision/data/cable_seg.pt since session 26 (issue 15): LCNetCable,
# its backbone started from PP-LCNetV3's pretrained weights, on the randomised domain and the real
# photographs from the first iteration (session 23's flags, with 320x256 crops since session 25), then
# a stage heavier on the real photographs at a third of the learning rate. Every stage's record, the one
# before inside it, is in cable_seg.json.
_LCNET = ("--architecture", "lcnet", *_REAL, *_RANDOMISED)
SHIPPED = Recipe(
    name="shipped",
    description="the stages of remodel_vision/data/cable_seg.pt: LCNetCable, pretrained backbone (docs/vision.md)",
    stages=(
        Stage("pretrained_randomised", (*_LCNET, "--iterations", "4000", "--lr", "3e-3", "--real-fraction", "0.5")),
        Stage(
            "real_heavy",
            (*_LCNET, "--iterations", "3000", "--lr", "1e-3", "--real-fraction", "0.65", "--seed", "1"),
        ),
    ),
)

RECIPES = {recipe.name: recipe for recipe in (SHIPPED, CABLENET_V2)}


def load_recipe(name_or_path: str) -> Recipe:
    """A recipe by name (``shipped``, ``cablenet_v2``) or from a JSON file; a file that is not a recipe is
    refused with why."""
    if name_or_path in RECIPES:
        return RECIPES[name_or_path]
    path = Path(name_or_path)
    if not path.is_file():
        raise InvalidValueError(f"--recipe {name_or_path}: neither a recipe ({', '.join(RECIPES)}) nor a file")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidValueError(f"{path}: not a JSON recipe ({exc})") from exc
    stages_data = data.get("stages") if isinstance(data, dict) else None
    if not isinstance(stages_data, list) or not stages_data:
        raise InvalidValueError(f"{path}: a recipe needs a non-empty list 'stages'")
    stages = []
    for k, item in enumerate(stages_data):
        arguments = item.get("arguments") if isinstance(item, dict) else None
        if not isinstance(arguments, list) or not all(isinstance(a, str) for a in arguments):
            raise InvalidValueError(f"{path}: stages[{k}] needs 'arguments', a list of strings")
        stages.append(Stage(str(item.get("name", f"stage{k + 1}")), tuple(arguments)))
    recipe = Recipe(str(data.get("name", path.stem)), str(data.get("description", "")), tuple(stages))
    check_recipe(recipe, where=str(path))
    return recipe


def check_recipe(recipe: Recipe, where: str) -> None:
    """Refuse a stage that sets what the runner or the machine sets (the user's flags would be overridden)."""
    for k, stage in enumerate(recipe.stages):
        for flag in (*MACHINE_FLAGS, *RUNNER_FLAGS):
            if flag in stage.arguments:
                raise InvalidValueError(
                    f"{where}: stage {k + 1} ({stage.name}) sets {flag}, which the command line or the runner gives"
                )


def stage_file(work_dir: Path, index: int, stage: Stage) -> Path:
    """Where stage ``index`` (0-based) writes its weights."""
    return work_dir / f"{index + 1:02d}_{stage.name}.pt"


def stage_argv(
    recipe: Recipe, index: int, work_dir: Path, machine_argv: list[str], initial_weights: str = ""
) -> list[str]:
    """The train_segmentation command line of stage ``index``: its flags, the machine's, its input, its output."""
    stage = recipe.stages[index]
    argv = [*stage.arguments, *machine_argv, "--output", str(stage_file(work_dir, index, stage))]
    previous = str(stage_file(work_dir, index - 1, recipe.stages[index - 1])) if index > 0 else initial_weights
    if previous:
        argv += ["--init-weights", previous]
    return argv


def finished_stage(work_dir: Path, index: int, stage: Stage) -> bool:
    """Whether stage ``index``'s weights are there with a record of the same flags (so it can be reused)."""
    weights = stage_file(work_dir, index, stage)
    record_path = weights.with_suffix(".json")
    if not (weights.is_file() and record_path.is_file()):
        return False
    try:
        record = json.loads(record_path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return isinstance(record, dict) and record.get("recipe_stage") == list(stage.arguments)
