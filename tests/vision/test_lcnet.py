"""LCNetCable: shapes at any even size, inference folding that keeps the function, its weights files."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")


def _with_statistics(net):  # batch norms and affines as training would leave them, not at their defaults
    for module in net.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
            module.weight.data.uniform_(0.5, 1.5)
            module.bias.data.uniform_(-0.2, 0.2)
    from remodel_vision.lcnet import ScalarAffine

    for module in net.modules():
        if isinstance(module, ScalarAffine):
            module.scale.data.uniform_(0.5, 1.5)
            module.shift.data.uniform_(-0.3, 0.3)
    return net.eval()


@pytest.mark.parametrize("size", [(64, 64), (102, 130), (480, 640)])
def test_the_output_has_the_input_size_whatever_its_multiple(size):
    from remodel_vision.lcnet import LCNetCable

    torch.manual_seed(0)
    net = LCNetCable().eval()
    with torch.inference_mode():
        assert net(torch.randn(1, 3, *size)).shape == (1, 1, *size)


@pytest.mark.parametrize(("pixel_skip", "decoder"), [(False, "light"), (True, "light"), (False, "joined")])
def test_folding_for_inference_keeps_the_function_and_drops_every_norm(pixel_skip, decoder):
    from remodel_vision.lcnet import LCNetCable, ScalarAffine, fold_for_inference

    torch.manual_seed(1)
    net = _with_statistics(LCNetCable((8, 8, 8, 8, 8), pixel_skip=pixel_skip, decoder=decoder))
    assert net.decoder == decoder
    x = torch.randn(2, 3, 96, 128)
    with torch.inference_mode():
        before = net(x)
        folded = fold_for_inference(net)
        after = folded(x.to(memory_format=torch.channels_last))
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    # The depthwise affines fold into the pointwise convolutions, except where squeeze-excite sits between.
    kept = sum(isinstance(m, ScalarAffine) for m in folded.modules())
    assert kept == 14 + 1  # every block's pointwise affine, one depthwise affine before squeeze-excite
    assert torch.allclose(before, after, atol=1e-4), float((before - after).abs().max())


@pytest.mark.parametrize(("pixel_skip", "decoder"), [(False, "light"), (True, "light"), (False, "joined")])
def test_a_weights_file_names_its_architecture_and_loads_as_it(tmp_path, pixel_skip, decoder):
    from remodel_vision.errors import WeightsError
    from remodel_vision.lcnet import LCNetCable
    from remodel_vision.segmentation import CableSegmenter, load_cable_net

    torch.manual_seed(2)
    net = _with_statistics(LCNetCable((8, 8, 8, 8, 8), pixel_skip=pixel_skip, decoder=decoder))
    path = tmp_path / "w.pt"
    state = {k: v.half() if v.is_floating_point() else v for k, v in net.state_dict().items()}
    header = {"architecture": "lcnet", "widths": [8] * 5, "full_resolution": True}
    if pixel_skip:  # files from before the option have no such key: they load as without it
        header["pixel_skip"] = True
    if decoder != "light":  # likewise for the decoder: no key is the light one
        header["decoder"] = decoder
    torch.save({**header, "state_dict": state}, path)
    loaded = load_cable_net(path)
    assert isinstance(loaded, LCNetCable) and loaded.widths == (8,) * 5 and loaded.pixel_skip == pixel_skip
    assert loaded.decoder == decoder
    segmenter = CableSegmenter(path, precision="float32")
    image = np.random.default_rng(0).integers(0, 255, (90, 121, 4), dtype=np.uint8)  # RGBA, odd width
    probability = segmenter.probability(image)
    assert probability.shape == (90, 121) and np.all((probability >= 0) & (probability <= 1))
    # The segmenter's folded network gives what the file's network gives (float16 weights both ways).
    from remodel_vision.segmentation import input_size, to_network_input

    size = input_size(121, 90, True)
    batch = to_network_input([image[:, :, :3].copy()], size)
    with torch.inference_mode():
        expected = torch.sigmoid(loaded.eval()(to_network_input([image[:, : size[0], :3].copy()], size)))[0, 0].numpy()
        batch = to_network_input([image[:, : size[0], :3].copy()], size)
        direct = torch.sigmoid(segmenter.net(batch))[0, 0].numpy()
    assert np.allclose(direct, expected, atol=1e-4)
    assert np.allclose(segmenter.probability(image[:, : size[0]]), expected, atol=1e-4)  # an even width as it is
    torch.save({"architecture": "transformer", "widths": [8], "state_dict": {}}, tmp_path / "x.pt")
    with pytest.raises(WeightsError, match="unknown architecture 'transformer'"):
        load_cable_net(tmp_path / "x.pt")
    torch.save({"architecture": "lcnet", "widths": [8] * 5, "state_dict": {}}, tmp_path / "empty.pt")
    with pytest.raises(WeightsError, match="does not hold segmentation weights"):
        load_cable_net(tmp_path / "empty.pt")


def test_widths_that_do_not_fit_the_five_scales_are_refused():
    from remodel_vision.errors import WeightsError
    from remodel_vision.lcnet import LCNetCable

    with pytest.raises(WeightsError, match="5 positive decoder widths"):
        LCNetCable((8, 8))
    with pytest.raises(WeightsError, match=r"decoder is one of .*'wide'"):
        LCNetCable(decoder="wide")
