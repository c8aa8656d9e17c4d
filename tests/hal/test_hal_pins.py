"""Every HAL component keeps the pins, parameters and functions it had (tests/hal/pins.json,
written before the code was reorganised): a user's HAL files name them."""
import json
from pathlib import Path

from support.pins import snapshot

KEPT = json.loads((Path(__file__).parent / "pins.json").read_text())


def test_every_component_keeps_its_pins_params_and_functions():
    now = snapshot()
    assert sorted(now) == sorted(KEPT)
    for what in KEPT:
        for kind in ("pins", "params", "functions"):
            gone = sorted(set(KEPT[what][kind]) - set(now[what][kind]))
            new = sorted(set(now[what][kind]) - set(KEPT[what][kind]))
            assert not gone and not new, f"{what}: {kind} gone {gone[:5]}, new {new[:5]}"
        assert now[what] == KEPT[what], f"{what}: a type or direction changed"


def test_the_kept_names_are_the_machines_own():
    """The file is the HAL's and not empty: the stepper machine's joints, stepgens and
    parport pins are in it as LinuxCNC names them."""
    parport = KEPT["configs/parport.ini"]
    for name in ("joint.0.motor-pos-cmd", "stepgen.0.position-cmd", "parport.0.pin-02-out",
                 "stepgen.3.step", "motion.digital-out-00", "iocontrol.0.coolant-mist"):
        assert name in parport["pins"], name
    assert parport["pins"]["stepgen.0.position-cmd"] == ["float", "in"]
    assert "stepgen.make-pulses" in parport["functions"]
    assert len(KEPT) == 23 and sum(len(v["pins"]) for v in KEPT.values()) > 700
