"""The mechanical finger models: the layer's compliance in its two limits, the load on the chord, the optics."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from sim_serial.errors import DeviceConfigError
from sim_serial.finger_mechanics import PRESETS, MechanicalFinger, PadMechanics, layer_compliance, make_finger_model
from sim_serial.tactile_physics import NO_CONTACT, FingerPhysics, WireContact
from sim_serial.virtual_finger import VirtualTactileDevice

REPO = Path(__file__).resolve().parents[2]


def ideal(mechanics: PadMechanics) -> MechanicalFinger:
    """Every cell alike and where it should be, no crosstalk: the mechanics alone."""
    return MechanicalFinger(
        dataclasses.replace(
            mechanics, placement_sigma_mm=0.0, saturation_spread=0.0, span_spread=0.0, crosstalk=0.0, load_tilt=0.0
        )
    )


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_the_layer_compliance_has_the_half_space_and_thin_layer_limits(name):
    m = PRESETS[name]
    e, nu, h = m.youngs_modulus_mpa, m.poisson_ratio, m.layer_thickness_mm
    short = np.array([20.0 / h, 40.0 / h])  # waves much shorter than the layer: a half-space
    assert layer_compliance(short, m) * short == pytest.approx(2 * (1 - nu**2) / e, rel=1e-6)
    long = np.array([0.0, 1e-4 / h])  # much longer: a thin layer in uniaxial strain
    assert layer_compliance(long, m) == pytest.approx(h * (1 + nu) * (1 - 2 * nu) / (e * (1 - nu)), rel=1e-3)


def test_a_nearly_incompressible_layer_is_stiff_for_long_waves_and_bulges_beside_the_wire():
    solid, thin = PRESETS["solid_silicone"], PRESETS["thin_layer"]

    def uniform_compliance(m: PadMechanics) -> float:  # per unit thickness and modulus
        return float(layer_compliance(np.array([0.0]), m)[0] * m.youngs_modulus_mpa / m.layer_thickness_mm)

    assert uniform_compliance(solid) < 0.15 * uniform_compliance(thin)  # nu 0.495 against 0.45
    finger = ideal(solid)
    deflection = finger.deflection_mm(WireContact(offset_mm=0.0, force_n=3.0)).reshape(5, 5)
    middle = deflection[:, 2]
    assert middle[2] > 0 and middle[1] < 0 and middle[3] < 0  # pressed under the wire, raised a row away


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_the_response_is_mirror_symmetric_and_follows_the_wire(name):
    finger = ideal(PRESETS[name])
    up = finger.response_v(WireContact(offset_mm=1.2, force_n=2.0)).reshape(5, 5)
    down = finger.response_v(WireContact(offset_mm=-1.2, force_n=2.0)).reshape(5, 5)
    assert up == pytest.approx(down[::-1, :], abs=1e-6)  # offset along the pad's y: rows mirror
    # The strongest row is the one under the wire.
    for offset_mm, row in ((0.0, 2), (3.55, 1), (-7.1, 4)):
        response = finger.response_v(WireContact(offset_mm=offset_mm, force_n=2.0)).reshape(5, 5)
        assert np.argmax(response[:, 2]) == row, offset_mm
    # Turned by 90 degrees, the map turns with it (to the grid's discretisation: 1 % of the peak).
    along_x = finger.response_v(WireContact(force_n=2.0)).reshape(5, 5)
    turned = finger.response_v(WireContact(angle_rad=math.pi / 2, force_n=2.0)).reshape(5, 5)
    assert turned == pytest.approx(along_x.T, abs=0.01 * np.abs(along_x).max())


def test_only_the_chord_over_the_pad_carries_the_load():
    finger = ideal(PRESETS["thin_layer"])
    assert np.abs(finger.response_v(WireContact(offset_mm=30.0, force_n=2.0))).max() == 0.0  # off the pad
    # A wire across a corner has a short chord: the same force presses harder where it lies.
    across = finger.deflection_mm(WireContact(offset_mm=0.0, force_n=2.0))  # a 25 mm chord
    # Through the corner cell (-7.1, +7.1) at 45 degrees: a 15 mm chord.
    corner = finger.deflection_mm(WireContact(offset_mm=7.1 * math.sqrt(2.0), angle_rad=math.pi / 4, force_n=2.0))
    assert corner[0] > 1.3 * across[12]
    assert np.abs(finger.response_v(NO_CONTACT)).max() == 0.0


@pytest.mark.parametrize("name", ["profile", *sorted(PRESETS)])
def test_a_load_heavier_toward_one_end_of_the_chord_is_felt_there(name):
    finger = FingerPhysics(gain_spread=0.0) if name == "profile" else ideal(PRESETS[name])
    even = finger.response_v(WireContact(force_n=1.0)).reshape(5, 5)  # along the pad's x, through the middle
    tilted = finger.response_v(WireContact(force_n=1.0, load_tilt=0.6)).reshape(5, 5)
    # The cells under the wire at +x (the wire's +u end) feel more, those at -x less, the middle about the same.
    # (By 5 % at least: the optics saturate, at 1 N less than at the grip's 5 N.)
    assert tilted[2, 4] > 1.05 * even[2, 4] and tilted[2, 0] < 0.95 * even[2, 0]
    assert tilted[2, 2] == pytest.approx(even[2, 2], rel=0.1)
    reverse = finger.response_v(WireContact(angle_rad=math.pi, force_n=1.0, load_tilt=0.6)).reshape(5, 5)
    assert reverse[2, 0] > reverse[2, 4]  # the same line the other way round: its +u end is at -x
    with pytest.raises(DeviceConfigError, match="load_tilt"):
        WireContact(load_tilt=1.0).validated()


def test_the_optics_saturate_and_differ_per_cell():
    finger = MechanicalFinger(PRESETS["thin_layer"], seed=2)
    light = finger.response_v(WireContact(force_n=1.0)).max()
    hard = finger.response_v(WireContact(force_n=8.0)).max()
    assert hard < 6.0 * light  # eight times the force, far less than eight times the signal
    assert hard < finger.spans_v.max()
    other = MechanicalFinger(PRESETS["thin_layer"], seed=3)
    assert not np.allclose(finger.spans_v, other.spans_v) and not np.allclose(finger.cell_x_mm, other.cell_x_mm)


def test_creep_approaches_the_final_response():
    finger = ideal(PRESETS["thick_layer"])
    contact = WireContact(force_n=2.0)
    final = finger.response_v(contact)
    early, later = finger.response_v(contact, 0.0), finger.response_v(contact, 1.0)
    assert np.abs(early).max() < np.abs(later).max() < np.abs(final).max()


def test_the_presets_are_physically_different_and_unlike_the_profile_model():
    contact = WireContact(offset_mm=0.7, angle_rad=0.2, force_n=2.0)
    shapes = {name: ideal(m).response_v(contact) for name, m in PRESETS.items()}
    shapes["profile"] = FingerPhysics(gain_spread=0.0).response_v(contact)
    names = sorted(shapes)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            x, y = shapes[a] / np.linalg.norm(shapes[a]), shapes[b] / np.linalg.norm(shapes[b])
            assert float(x @ y) < 0.995, (a, b)


def test_a_bad_preset_or_model_name_is_refused():
    with pytest.raises(DeviceConfigError, match="poisson_ratio"):
        MechanicalFinger(dataclasses.replace(PRESETS["thin_layer"], poisson_ratio=0.5))
    with pytest.raises(DeviceConfigError, match="finger_model"):
        make_finger_model("rubber")


def test_the_virtual_board_sends_a_mechanical_fingers_counts():
    from remodel_tactile import protocol as proto

    device = VirtualTactileDevice("/nonexistent/ttyUSB0", ["F001"], finger_model="thick_layer")
    device.set_contact(WireContact(force_n=2.0))
    assert isinstance(device.fingers[0].physics, MechanicalFinger)
    (reply,) = device.handle_bytes(proto.encode_frame(proto.FrameType.POLL, 0, 1))
    counts = proto.decode_sample(proto.decode_frame(reply).payload, 25).counts
    rest = device.fingers[0].physics.baselines_v / proto.VOLTS_PER_COUNT
    assert np.max(counts - rest) > 300  # pressed


def test_the_simulated_fingers_share_no_import_with_the_estimators():
    """No inverse crime: the finger models do not import the estimators, nor the estimators them."""
    estimators = {
        "remodel_tactile.wire_fit",
        "remodel_tactile.refined_fit",
        "remodel_tactile.learned_fit",
        "remodel_tactile.calibrated_estimate",
    }

    def imports(path):  # type: ignore[no-untyped-def]
        return {
            (node.module if isinstance(node, ast.ImportFrom) else alias.name) or ""
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Import | ast.ImportFrom)
            for alias in node.names
        }

    models = ("finger_mechanics.py", "tactile_physics.py", "foundation_finger.py")
    for path in (REPO / "sim_serial/sim_serial" / name for name in models):
        assert not imports(path) & estimators, path.name
    # The estimators import nothing of the simulator (their docs may name it).
    for name in ("wire_fit.py", "refined_fit.py", "learned_fit.py", "calibrated_estimate.py"):
        imported = imports(REPO / "remodel_tactile/remodel_tactile" / name)
        assert imported and not any(m.split(".")[0] == "sim_serial" for m in imported), name
