"""The words and codes of the RS274/NGC interpreter (:mod:`deltakins.gcode.interp`):
its axes, length units and the G and M codes by modal group, with those deltakins
refuses by name (and _g, a G code in tenths as written).  Constants, shared by the
interpreter's modules."""
from __future__ import annotations

AXES = "xyzabcuvw"  # every axis LinuxCNC has, in its order (positions, #5161.., #5420..)
RS274_AXES = "xyzabc"  # the standalone rs274's machine: a U V W word is "Bad character"
LINEAR = (0, 1, 2, 6, 7, 8)  # lengths (program units); the others are angles (deg)
MM_PER_INCH = 25.4
# the machine's length unit per mm (LinuxCNC's GET_EXTERNAL_LENGTH_UNITS): 1/25.4 for an
# inch machine ([TRAJ]LINEAR_UNITS), and as LinuxCNC's standalone rs274 answers it
LENGTH_UNITS = {"mm": 1.0, "in": 1.0 / 25.4}
RS274_LENGTH_UNITS = 0.03937007874016

# G codes (in tenths) by modal group, as LinuxCNC groups them
G_GROUPS = {
    0: (40, 53, 100, 280, 281, 300, 301, 520, 530, 920),
    1: (0, 10, 20, 30, 800),
    2: (170, 180, 190),
    3: (900, 910),
    4: (901, 911),
    5: (930, 940),
    6: (200, 210),
    7: (400,),
    8: (490,),
    10: (980, 990),
    12: (540, 550, 560, 570, 580, 590, 591, 592, 593),
    13: (610, 611, 640),
    # LinuxCNC 2.9 takes G92.1/G92.2/G92.3 beside another code of group 0 (G4, G92...),
    # after it and before the motion
    11: (921, 922, 923),
}
GROUP_OF_G = {code: group for group, codes in G_GROUPS.items() for code in codes}
M_GROUPS = {
    4: (0, 1, 2, 30, 60, 99),
    5: (62, 63, 64, 65, 66, 67, 68),
    7: (3, 4, 5),
    8: (7, 8, 9),
}
GROUP_OF_M = {code: group for group, codes in M_GROUPS.items() for code in codes}
UNSUPPORTED_G = {
    330: "G33 (spindle synchronized motion)", 331: "G33.1 (rigid tapping)",
    382: "G38.2 (probing)", 383: "G38.3 (probing)", 384: "G38.4 (probing)",
    385: "G38.5 (probing)", 410: "G41 (cutter compensation)", 411: "G41.1",
    420: "G42 (cutter compensation)", 421: "G42.1", 430: "G43 (tool length offset)",
    431: "G43.1", 432: "G43.2", 50: "G5 (spline)", 51: "G5.1", 52: "G5.2", 70: "G7",
    80: "G8", 730: "G73 (canned cycle)", 760: "G76", 810: "G81 (canned cycle)",
    820: "G82", 830: "G83", 840: "G84", 850: "G85", 860: "G86", 870: "G87", 880: "G88",
    890: "G89", 950: "G95 (feed per revolution)", 960: "G96", 970: "G97",
    171: "G17.1", 181: "G18.1", 191: "G19.1",
    700: "G70 (lathe cycle)", 710: "G71 (lathe cycle)", 711: "G71.1", 712: "G71.2",
    720: "G72 (lathe cycle)", 721: "G72.1", 722: "G72.2", 740: "G74 (canned cycle)",
}
# M codes LinuxCNC has that deltakins refuses, by name (it has no overrides to switch)
UNSUPPORTED_M = {6: "M6 (tool change)", 61: "M61 (tool change)",
                 48: "M48 (feed and spindle overrides on)", 49: "M49 (overrides off)",
                 50: "M50 (feed override control)", 51: "M51 (spindle override control)",
                 52: "M52 (adaptive feed control)", 53: "M53 (feed stop control)",
                 19: "M19 (spindle orientation)", 70: "M70 (save modal state)",
                 71: "M71 (invalidate modal state)", 72: "M72 (restore modal state)",
                 73: "M73 (save and autorestore modal state)"}


def _g(code: int) -> str:
    return f"G{code // 10}" if code % 10 == 0 else f"G{code // 10}.{code % 10}"
