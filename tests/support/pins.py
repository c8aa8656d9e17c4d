"""Every HAL component's pins, parameters and functions, as a dict that a JSON file
keeps: the shipped configs' machines wired as a run wires them, and each module
loaded on its own (its step types, port directions and channel kinds).  The file
(tests/hal/pins.json) holds the names as they were before the code was reorganised;
the test holds every later layout to them."""
from __future__ import annotations

from . import ROOT

#: (module, loadrt arguments) loaded on their own, one HAL each
MODULES = [
    ("stepgen", "step_type=0,1,2"),
    ("hal_parport", 'cfg="0x378 out 0x278 in"'), ("sampler", "depth=10 cfg=fbsu"),
    ("rotarydeltakins", ""), ("deltakins", ""), ("deltakins", "conventions=seed"),
]


def _dump(hal) -> dict:
    return {"pins": {n: [p.type, p.dir] for n, p in sorted(hal.pins.items())},
            "params": {n: [p.type, p.dir] for n, p in sorted(hal.params.items())},
            "functions": sorted(hal.functions)}


def snapshot() -> dict:
    from deltakins.config import Ini
    from deltakins.hal.components import MAKERS, OWN
    from deltakins.hal.core import Hal
    from deltakins.hal.halcmd import Halcmd
    from deltakins.run import wire

    out = {}
    for cfg in ("configs/sim.ini", "configs/parport.ini"):
        hal, _ = wire(Ini.read(ROOT / cfg), [])
        out[cfg] = _dump(hal)
        hal.close()
    lines = [f"loadrt {name} count=2" for name in sorted(MAKERS) + sorted(OWN)]
    lines += [f"loadrt {name} {args}".rstrip() for name, args in MODULES]
    lines.append("loadrt stepdriver count=2 port=0")  # after hal_parport's port 0
    for line in lines:
        hal = Hal()
        pre = ['loadrt hal_parport cfg="0x378 out"'] if "stepdriver" in line else []
        cmd = Halcmd(hal, out=lambda s: None)
        for text in pre + [line]:
            cmd.run_text(text + "\n", "pins")
        out[line] = _dump(hal)
        hal.close()
    return out


if __name__ == "__main__":  # cd tests && python -m support.pins: the file rewritten (a new component)
    import json

    (ROOT / "tests" / "hal" / "pins.json").write_text(json.dumps(snapshot(), indent=0, sort_keys=True))
