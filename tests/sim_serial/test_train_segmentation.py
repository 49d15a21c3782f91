"""train_segmentation end to end: one process, and two under torchrun (DistributedDataParallel over gloo)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("torch")


def _run(args: list[str], tmp_path, timeout_s: float = 180.0) -> subprocess.CompletedProcess[str]:
    # faulthandler: a process that aborts (SIGABRT in C++) prints its Python stack into stderr below.
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONFAULTHANDLER": "1"}
    return subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout_s)


TINY = ["--iterations", "2", "--synthetic", "2", "--batch", "2", "--widths", "4", "8", "--threads", "1"]


def test_one_process_trains_and_writes_weights_and_record(tmp_path):
    from remodel_vision.segmentation import load_cable_net

    done = _run([sys.executable, "-m", "sim_serial.train_segmentation", *TINY, "--output", "w.pt"], tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    record = json.loads((tmp_path / "w.json").read_text())
    assert record["processes"] == 1 and record["global_batch"] == 2 and record["iterations"] == 2
    assert load_cable_net(tmp_path / "w.pt").widths == (4, 8)


def test_two_processes_under_torchrun_train_one_model(tmp_path):
    args = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    done = _run([*args, "-m", "sim_serial.train_segmentation", *TINY, "--device", "cpu", "--output", "d.pt"], tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    record = json.loads((tmp_path / "d.json").read_text())
    assert record["processes"] == 2 and record["backend"] == "gloo" and record["global_batch"] == 4
    # Both processes end with the same weights: their gradients were averaged at every step.
    first, second = record["parameter_abs_sum_per_process"]
    assert first == pytest.approx(second, rel=1e-9)
    assert done.stdout.count("wrote d.pt") == 1  # rank 0 reports, rank 1 stays quiet


def test_randomised_pool_holds_empty_frames_and_photographs(tmp_path):
    import numpy as np
    from sim_serial.train_segmentation import augment_batch, synthetic_pool

    photo = np.zeros((300, 400, 3), np.uint8)
    photo[..., 2] = 220
    pool = synthetic_pool(
        40, np.random.default_rng(0), full_resolution=True, progress=False, scenes="randomised", photos=[photo]
    )
    assert len(pool) == 40
    empty = [mask for _, mask, _ in pool if not mask.any()]
    assert 0 < len(empty) < 10  # about EMPTY_SCENE_FRACTION of the pool: hard negatives with no cable
    x, y = augment_batch(pool, 4, np.random.default_rng(1), (64, 48), augment="strong")
    assert tuple(x.shape) == (4, 3, 48, 64) and tuple(y.shape) == (4, 1, 48, 64)
    assert float(y.min()) >= 0.0 and float(y.max()) <= 1.0
    with pytest.raises(ValueError, match="augment"):
        augment_batch(pool, 1, np.random.default_rng(1), augment="wild")
    with pytest.raises(ValueError, match="scenes"):
        synthetic_pool(1, np.random.default_rng(0), progress=False, scenes="cartoon")


def test_lattice_scenes_add_thin_and_thick_cables_over_ruled_surfaces():
    import numpy as np
    from sim_serial.train_segmentation import randomised_specs, synthetic_pool

    plain = randomised_specs(photos=False)
    lattice = [spec for spec in randomised_specs(photos=False, lattice=True) if spec.background == "lattice"]
    assert not any(spec.background == "lattice" for spec in plain)
    assert sorted(spec.diameter_m[1] for spec in lattice) == sorted({spec.diameter_m[1] for spec in plain})
    pool = synthetic_pool(
        30, np.random.default_rng(2), full_resolution=True, progress=False, scenes="randomised_lattice"
    )
    assert len(pool) == 30 and any(mask.any() for _, mask, _ in pool)
    assert any(not mask.any() for _, mask, _ in pool)  # its empty frames too


def test_background_defocus_reaches_every_randomised_spec_and_is_refused_without_them(tmp_path, capsys):
    from sim_serial.train_segmentation import main, randomised_specs

    assert {spec.background_defocus_fraction for spec in randomised_specs(photos=False)} == {0.0}
    assert {spec.background_defocus_fraction for spec in randomised_specs(False, True, 0.3)} == {0.3}
    for argv, message in (
        (["--background-defocus", "0.3"], "randomised"),
        (["--scenes", "randomised", "--background-defocus", "1.5"], "between 0 and 1"),
    ):
        with pytest.raises(SystemExit):
            main([*argv, "--output", str(tmp_path / "w.pt")])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "w.pt").exists()


def test_leaving_a_real_set_out_trains_on_none_of_its_images(tmp_path):
    import cv2
    import numpy as np
    from sim_serial.train_segmentation import real_pool

    images, masks = tmp_path / "cables_segmentation_real" / "images", tmp_path / "cables_segmentation_real" / "masks"
    images.mkdir(parents=True)
    masks.mkdir()
    for k in range(6):
        cv2.imwrite(str(images / f"img{k}.png"), np.full((48, 64, 3), 30 * k, np.uint8))
        cv2.imwrite(str(masks / f"img{k}.png"), np.full((48, 64), 255 * (k % 2), np.uint8))
    # No cables_dataset folder at all: leaving that set out must not even look for it.
    pool, record = real_pool(str(tmp_path), sets=("cables_segmentation_real",))
    assert len(pool) == 4 and record["cables_dataset_never_trained_on"] == ["all of it"]
    assert record["cables_segmentation_real_test_never_trained_on"] == ["img5"]
    assert record["cables_segmentation_real_validation_never_trained_on"] == ["img2"]
    with pytest.raises(ValueError, match="real sets"):
        real_pool(str(tmp_path), sets=("kitti",))


def test_strong_crops_turn_a_quarter_half_the_time_but_never_a_set_with_one_sided_masks():
    """Scenes run mostly left to right: half the strong crops are turned so that cables also run up and down
    (a network trained without it missed vertical cables); a no-mirror set keeps its offset's side."""
    import numpy as np
    from sim_serial.train_segmentation import augment_batch

    image = np.zeros((480, 640, 3), np.uint8)
    mask = np.zeros((480, 640), np.float32)
    mask[200:210, :] = 1.0  # one horizontal cable

    def vertical(pool) -> int:  # type: ignore[no-untyped-def]
        _, y = augment_batch(pool, 64, np.random.default_rng(0), (320, 240), augment="strong")
        return sum(int(y[k, 0].sum(0).max() > y[k, 0].sum(1).max()) for k in range(64))

    assert 20 <= vertical([(image, mask, True)]) <= 44
    assert vertical([(image, mask, False)]) == 0
    _, classic = augment_batch([(image, mask, True)], 32, np.random.default_rng(0), (320, 240))
    assert all(classic[k, 0].sum(1).max() >= classic[k, 0].sum(0).max() for k in range(32))  # classic never turns


def test_pasted_cables_keep_their_pixels_and_target_and_the_rest_is_the_new_background():
    import numpy as np
    from sim_serial.train_segmentation import IGNORED, paste_cables

    image = np.full((48, 64, 3), 200, np.uint8)  # a pale table
    image[20:26, :] = (10, 20, 200)  # a blue cable
    mask = np.zeros((48, 64), np.float32)
    mask[20:26, :] = 1.0
    mask[18:20, :] = mask[26:28, :] = IGNORED  # a band the loss leaves out: not cut out with the cable
    background = np.zeros((48, 64, 3), np.uint8)
    background[..., 1] = 90  # a green panel
    # Whichever recolouring is drawn: the cable's core comes from the crop, far pixels from the background.
    recoloured = 0
    for seed in range(8):
        out = paste_cables(image, mask, background, np.random.default_rng(seed))
        assert out.shape == image.shape and out.dtype == np.uint8
        assert (out[:14] == background[:14]).all() and (out[32:] == background[32:]).all()
        core = out[22:24].reshape(-1, 3)
        assert (core == core[0]).all()  # one colour along the cable: the crop's, recoloured or not
        recoloured += int(not (core[0] == (10, 20, 200)).all())
        assert not (out[18] == image[18]).all()  # the pale band beside the cable was not carried along
    assert 1 <= recoloured <= 7  # about half of them
    with pytest.raises(ValueError, match="differ"):
        paste_cables(image, mask, background[:10], np.random.default_rng(0))


def test_real_crops_are_pasted_onto_cable_free_frames_at_the_share_asked():
    import numpy as np
    from sim_serial.train_segmentation import augment_batch, paste_backgrounds

    image = np.full((120, 160, 3), 255, np.uint8)
    mask = np.zeros((120, 160), np.float32)
    rendered = paste_backgrounds(3, np.random.default_rng(0), full_resolution=True, progress=False)
    assert len(rendered) == 3 and all(frame.shape == (480, 640, 3) for frame in rendered)
    # A checkerboard to paste onto, so that every crop of it shows that it was pasted.
    frames = [
        np.kron((np.indices((30, 40)).sum(0) % 2) * 200, np.ones((4, 4)))[..., None].repeat(3, 2).astype(np.uint8)
    ]
    pool = [(image, mask, True)]

    def changed(share: float) -> int:
        x, _ = augment_batch(pool, 40, np.random.default_rng(2), (64, 48), "classic", frames, share)
        # A white crop stays one flat colour under the colour jitter; a pasted one shows the frame's texture.
        return sum(int(x[k].std(dim=(1, 2)).max() > 0.05) for k in range(40))

    assert changed(0.0) == 0 and changed(1.0) == 40 and 8 <= changed(0.5) <= 32
    with pytest.raises(ValueError, match="paste_fraction"):
        augment_batch(pool, 1, np.random.default_rng(0), (64, 48), paste_fraction=0.5)


def _tiny_recipe(tmp_path, stages=2):
    tiny = [a for a in TINY if a not in ("--threads", "1")]
    recipe = {
        "name": "tiny",
        "description": "two steps a stage",
        "stages": [{"name": f"s{k + 1}", "arguments": [*tiny, "--seed", str(k)]} for k in range(stages)],
    }
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(recipe))
    return path


def test_a_recipe_runs_its_stages_in_turn_and_reuses_finished_ones(tmp_path):
    recipe = _tiny_recipe(tmp_path)
    command = [sys.executable, "-m", "sim_serial.train_segmentation", "--recipe", str(recipe), "--threads", "1"]
    done = _run([*command, "--output", "out/w.pt"], tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    stages = tmp_path / "out" / "w_stages"
    first, second = (json.loads((stages / f"0{k}_s{k}.json").read_text()) for k in (1, 2))
    assert "initial_weights" not in first["data"]
    assert second["data"]["initial_weights"] == "out/w_stages/01_s1.pt"  # each stage starts from the one before
    assert second["data"]["initial_weights_record"]["seed"] == 0 and second["seed"] == 1
    record = json.loads((tmp_path / "out" / "w.json").read_text())
    assert record["recipe"] == "tiny" and record["recipe_stages"] == ["s1", "s2"]
    assert (tmp_path / "out" / "w.pt").read_bytes() == (stages / "02_s2.pt").read_bytes()
    # Run again: both stages are found finished and reused, nothing is retrained.
    again = _run([*command, "--output", "out/w.pt"], tmp_path)
    assert again.returncode == 0, again.stderr[-2000:]
    assert again.stdout.count("reused") == 2 and "training" not in again.stdout + again.stderr
    # A changed first stage is trained anew, and so is the one after it, which starts from its weights.
    data = json.loads(recipe.read_text())
    data["stages"][0]["arguments"] += ["--lr", "1e-3"]
    recipe.write_text(json.dumps(data))
    rerun = _run([*command, "--output", "out/w.pt"], tmp_path)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert "reused" not in rerun.stdout
    assert json.loads((stages / "01_s1.json").read_text())["learning_rate"] == 1e-3


@pytest.mark.parametrize(("name", "stages"), [("shipped", 2), ("cablenet_v2", 8)])
def test_each_named_recipe_prints_its_chained_stages_that_parse(name, stages):
    import contextlib
    import io

    from sim_serial.segmentation_recipes import RECIPES
    from sim_serial.train_segmentation import build_parser, main

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["--recipe", name, "--print-stages", "--real-data", "D", "--output", "o/c.pt"]) == 0
    lines = printed.getvalue().splitlines()
    recipe = RECIPES[name]
    assert len(lines) == len(recipe.stages) == stages
    for k, line in enumerate(lines):
        words = line.split()
        assert words[0] == "train_segmentation" and words[words.index("--real-data") + 1] == "D"
        assert words[words.index("--output") + 1] == f"o/c_stages/{k + 1:02d}_{recipe.stages[k].name}.pt"
        if k:
            assert (
                words[words.index("--init-weights") + 1]
                == lines[k - 1].split()[lines[k - 1].split().index("--output") + 1]
            )
        else:
            assert "--init-weights" not in words
        build_parser().parse_args(words[1:])  # every stage's command line is one train_segmentation takes
    if name == "cablenet_v2":  # half size first, full resolution from the third stage
        assert "--full-resolution" not in lines[1] and "--full-resolution" in lines[2]
    else:  # the pretrained LCNetCable at full resolution throughout
        assert all("--architecture lcnet" in line and "--full-resolution" in line for line in lines)


def test_a_recipe_is_refused_with_what_is_wrong(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"stages": [{"arguments": ["--iterations", "2", "--output", "x.pt"]}]}))
    base = [sys.executable, "-m", "sim_serial.train_segmentation"]
    done = _run([*base, "--recipe", str(bad)], tmp_path)
    assert done.returncode == 1 and "stage 1" in done.stderr and "--output" in done.stderr
    done = _run([*base, "--recipe", "no_such_recipe"], tmp_path)
    assert done.returncode == 1 and "shipped" in done.stderr
    done = _run([*base, "--recipe", "shipped", "--iterations", "5"], tmp_path)
    assert done.returncode == 2 and "--iterations" in done.stderr and not list(tmp_path.glob("**/*.pt"))
    done = _run([*base, "--recipe", "shipped"], tmp_path)  # it trains on real photographs: say where they are
    assert done.returncode == 2 and "--real-data" in done.stderr and not list(tmp_path.glob("**/*.pt"))
    (tmp_path / "broken.json").write_text("{not json")
    done = _run([*base, "--recipe", str(tmp_path / "broken.json")], tmp_path)
    assert done.returncode == 1 and "not a JSON recipe" in done.stderr


def test_the_shipped_recipe_is_what_the_shipped_weights_record_says_they_were_trained_with():
    from remodel_vision.segmentation import DEFAULT_WEIGHTS
    from sim_serial.segmentation_recipes import SHIPPED
    from sim_serial.train_segmentation import build_parser

    record = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    chain = []
    while record is not None:  # each stage's record holds the one it started from
        chain.append(record)
        record = record["data"].get("initial_weights_record")
    chain.reverse()
    assert len(chain) == len(SHIPPED.stages)
    parser = build_parser()
    for stage, trained in zip(SHIPPED.stages, chain, strict=True):
        args = parser.parse_args(list(stage.arguments))
        assert args.iterations == trained["iterations"], stage.name
        assert args.lr == pytest.approx(trained["learning_rate"]), stage.name
        assert args.real_fraction == pytest.approx(trained["real_fraction"]), stage.name
        assert args.seed == trained["seed"], stage.name
        assert args.scenes == trained["data"].get("scenes", "classic"), stage.name
        assert args.augment == trained["data"].get("augment", "classic"), stage.name
        assert args.synthetic == trained["data"]["synthetic_scenes"], stage.name
        assert args.architecture == trained.get("architecture", "cablenet"), stage.name
    # The network turns full-resolution at the stage that asks for it first.
    first_full = next(k for k, trained in enumerate(chain) if "full resolution" in trained["network"])
    asking = [k for k, stage in enumerate(SHIPPED.stages) if "--full-resolution" in stage.arguments]
    assert asking[0] == first_full


def test_an_ignored_band_around_narrow_masks_is_left_out_of_the_loss():
    import numpy as np
    import torch
    from sim_serial.train_segmentation import IGNORED, augment_batch, ignore_band, loss_fn

    soft = np.zeros((60, 80), np.float32)
    soft[28:32, :] = 1.0  # a stroke 4 px wide, drawn narrower than its cable
    banded = ignore_band(soft, 3)
    assert np.all(banded[28:32] == 1.0)  # the stroke stays cable
    assert np.all(banded[25:28] == IGNORED) and np.all(banded[32:35] == IGNORED)  # 3 px either side: ignored
    assert np.all(banded[:25] == 0.0) and np.all(banded[35:] == 0.0)  # farther out: background, as before
    assert np.array_equal(ignore_band(soft, 0), soft)
    # Crops keep the band ignored (resampling may blur its edge, never into cable or background).
    image = np.full((60, 80, 3), 128, np.uint8)
    _, y = augment_batch([(image, banded, True)], 8, np.random.default_rng(0), (40, 30))
    values = set(np.unique(y.numpy()).round(6))
    assert IGNORED in values and all(v == IGNORED or 0.0 <= v <= 1.0 for v in values)
    # What the network says on ignored pixels changes nothing; on the others it does.
    target = torch.from_numpy(banded)[None, None]
    logits = torch.zeros_like(target)
    base = loss_fn(logits, target)
    on_band = logits.clone()
    on_band[target == IGNORED] = 5.0
    assert float(loss_fn(on_band, target)) == pytest.approx(float(base), abs=1e-6)
    off_band = logits.clone()
    off_band[target == 0.0] = 5.0
    assert float(loss_fn(off_band, target)) > float(base) + 0.1


def test_lcnet_trains_on_crops_it_need_not_pad_and_cablenet_keeps_its_crop():
    from remodel_vision.lcnet import PAD_MULTIPLE, LCNetCable
    from remodel_vision.segmentation import CableNet
    from sim_serial.train_segmentation import CROP, training_crop

    # A 640x480 frame is a whole multiple of LCNetCable's padding: so must its training crops be, or the edge
    # it pads in training is not the edge it sees at run time (session 25's band along the bottom).
    crop = training_crop(LCNetCable((8, 8, 8, 8, 8)))
    assert crop == (320, 256) and crop[0] % PAD_MULTIPLE == 0 and crop[1] % PAD_MULTIPLE == 0
    assert training_crop(CableNet(full_resolution=True)) == (CROP[0] * 2, CROP[1] * 2)
    assert training_crop(CableNet()) == CROP
