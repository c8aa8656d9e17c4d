"""The kinematics modules as HAL components, as LinuxCNC has them: ``loadrt
rotarydeltakins`` (LinuxCNC's; no arguments) and ``loadrt deltakins
[conventions=rotarydelta|seed]`` (deltakins' own module, see csrc/linuxcnc/), each
with its pins (float in unless said):

* both: ``NAME.platformradius``, ``thighlength``, ``shinlength``, ``footradius`` (R,
  l1, l2, r: rotarydeltakins' names and meanings);
* deltakins: ``deltakins.toollength`` (lE), ``deltakins.exact`` (bit in: the chain
  pins instead of the four lengths), ``deltakins.chain.N.KEY`` (the [CHAIN_n] keys,
  lower case with dashes), ``deltakins.status`` (s32 out), ``deltakins.fail-count``
  (u32 out).

The pins start at the machine's [KINS] geometry where its INI has one (R r l1 l2 lE;
the chain pins at its [CHAIN_n], deltakins.exact TRUE then), else at the module's
defaults (10, 10, 14, 6 and the nominal chains of those, as LinuxCNC's); a
HAL file's ``setp`` or ``sets`` then sets them.  Their values once the HAL files are
run are the machine's kinematics (:func:`robot_from_hal`): one geometry for the check,
the planner and motion.  Lengths are in the machine's units ([TRAJ]LINEAR_UNITS).
"""
from __future__ import annotations

from typing import Dict, Optional

from .core import BIT, FLOAT, IN, OUT, S32, U32, Component, Hal, HalError

LENGTHS = ("platformradius", "thighlength", "shinlength", "footradius")
DEFAULTS = {"platformradius": 10.0, "thighlength": 10.0, "shinlength": 14.0, "footradius": 6.0}
# the four pins and the [KINS] keys they are
KINS_KEYS = {"platformradius": "R", "thighlength": "l1", "shinlength": "l2", "footradius": "r"}
CHAIN_PINS = ("base-radius", "base-angle", "base-height", "axis-yaw", "axis-tilt",
              "theta-offset", "l1", "l2", "platform-radius", "platform-angle",
              "platform-height")
MODULES = ("rotarydeltakins", "deltakins")


def _start_values(hal: Hal) -> Dict[str, float]:
    """The geometry the pins start at: the machine's [KINS] where its INI gives it."""
    ini = getattr(hal, "config_ini", None)
    values = dict(DEFAULTS, toollength=0.0)
    if ini is None:
        return values
    for pin, key in KINS_KEYS.items():
        if ini.get("KINS", key) is not None:
            values[pin] = ini.number("KINS", key)
    values["toollength"] = ini.number("KINS", "lE", 0.0)
    return values


def _refuse_second(hal: Hal, name: str) -> None:
    for other in MODULES:
        if other in hal.components:
            raise HalError(f"{name}: a kinematics module is loaded already ({other}): "
                           "LinuxCNC's motion has one")


def load_rotarydeltakins(hal: Hal, options: Dict[str, str]) -> None:
    """``loadrt rotarydeltakins`` (it takes no arguments, as LinuxCNC's)."""
    for key, value in options.items():
        raise HalError(f"rotarydeltakins: Unknown parameter `{key}={value}'")
    _refuse_second(hal, "rotarydeltakins")
    comp = Component(hal, "rotarydeltakins")
    start = _start_values(hal)
    for pin in LENGTHS:
        comp.newpin(pin, FLOAT, IN).value = start[pin]
    comp.ready()
    _watch(hal, comp)


def load_deltakins(hal: Hal, options: Dict[str, str]) -> None:
    """``loadrt deltakins [conventions=rotarydelta|seed]``."""
    for key, value in options.items():
        if key != "conventions":
            raise HalError(f"deltakins: Unknown parameter `{key}={value}'")
        if value not in ("rotarydelta", "seed"):
            raise HalError(f"deltakins: conventions={value}: it is rotarydelta (LinuxCNC's "
                           "frame and joint sign, the default) or seed (deltakins')")
    _refuse_second(hal, "deltakins")
    comp = Component(hal, "deltakins")
    comp.conventions = options.get("conventions", "rotarydelta")
    start = _start_values(hal)
    for pin in LENGTHS:
        comp.newpin(pin, FLOAT, IN).value = start[pin]
    comp.newpin("toollength", FLOAT, IN).value = start["toollength"]
    chains = _start_chains(hal, start)
    comp.newpin("exact", BIT, IN).value = chains is not None and _is_exact(hal)
    for i in range(3):
        for key in CHAIN_PINS:
            comp.newpin(f"chain.{i}.{key}", FLOAT, IN).value = \
                getattr(chains[i], key.replace("-", "_"))
    comp.newpin("status", S32, OUT).value = 0
    comp.newpin("fail-count", U32, OUT).value = 0
    comp.ready()
    _watch(hal, comp)


_OUTPUTS = ("status", "fail-count")


def _watch(hal: Hal, comp: Component) -> None:
    """A run plans the whole program with the geometry the pins have as its threads
    start: a pin that changes after that (a user component's setp) is a fault, the run
    aborts, where LinuxCNC's kinematics would change under the moving robot."""
    state: Dict[str, object] = {}

    def snapshot() -> None:
        state["start"] = [(n, p, p.value) for n, p in comp.pins.items()
                          if not n.endswith(_OUTPUTS)]
        state["pins"] = [p for _, p, _ in state["start"]]
        state["values"] = [v for _, _, v in state["start"]]

    def changed():
        # asked after every stretch of a run: the (pin, value) pairs, no lookups by name;
        # all the values at once first (a list compares as its values do: == each, a
        # fresh float never the same object as the one kept, so a NaN differs)
        if "start" not in state or "fault" in state:
            return [state["fault"]] if "fault" in state else []
        if [pin._cell[0] for pin in state["pins"]] == state["values"]:
            return []
        for name, pin, value in state["start"]:
            now = pin.value
            if now != value:
                state["fault"] = (hal.time_ns, f"{comp.prefix}.{name} changed from {value} to "
                                  f"{now} during the run: deltakins plans the program with the "
                                  "geometry the HAL files set, it cannot change under a move")
                return [state["fault"]]
        return []
    hal.start_hooks.append(snapshot)
    hal.add_fault_source(changed)


def _is_exact(hal: Hal) -> bool:
    ini = getattr(hal, "config_ini", None)
    return ini is not None and any(ini.has_section(f"CHAIN_{i}") for i in range(3))


def _start_chains(hal: Hal, start: Dict[str, float]):
    """The chains the pins start at: the INI's exact model ([CHAIN_n]), else, as
    LinuxCNC's module has them, the nominal chains of its default lengths."""
    from ..kinematics import Chain, Delta

    if _is_exact(hal):
        return Delta.from_ini(hal.config_ini).chains
    d = DEFAULTS
    return [Chain.nominal(i, d["platformradius"], d["footradius"], d["thighlength"],
                          d["shinlength"]) for i in range(3)]


def loaded(hal: Hal) -> Optional[Component]:
    """The kinematics module's component, where the HAL files loaded one."""
    for name in MODULES:
        if name in hal.components:
            return hal.components[name]
    return None


def robot_from_hal(hal: Hal):
    """The machine's kinematics from the module's pins as they are (a Delta in the
    module's frame), or None where no kinematics module is loaded.  Raises ValueError
    for pins that make no robot (a length not positive, not finite)."""
    from ..kinematics import Chain, Delta

    comp = loaded(hal)
    if comp is None:
        return None
    v = {pin: float(comp.pins[pin].value) for pin in LENGTHS}
    if comp.name == "rotarydeltakins":
        return Delta(v["platformradius"], v["footradius"], v["thighlength"], v["shinlength"],
                     0.0, frame="rotarydelta")
    frame = "seed" if comp.conventions == "seed" else "rotarydelta"
    lE = float(comp.pins["toollength"].value)
    if comp.pins["exact"].value:
        chains = [Chain(**{key.replace("-", "_"): float(comp.pins[f"chain.{i}.{key}"].value)
                           for key in CHAIN_PINS}) for i in range(3)]
        return Delta.exact(chains, lE, frame=frame)
    return Delta(v["platformradius"], v["footradius"], v["thighlength"], v["shinlength"], lE,
                 frame=frame)
