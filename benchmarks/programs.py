"""Programs the benchmarks write: the everyday delta workload, the Adept cycle (25 mm up,
305 mm across, 25 mm down and back) repeated, G64 P1, 35 ms dwells at pick and at place."""


def adept_program(cycles: int, title: str, park: bool = False) -> str:
    """The Adept cycle ``cycles`` times; ``park``: a rapid to (0, 0, -900) before M2."""
    return (f"({title})\n"
            "G21 G90 G17 G54 G94\n"
            "G0 X-152.5 Y0 Z-1000\n"
            "G64 P1\n"
            "F30000\n"
            f"o10 repeat [{cycles}]\n"
            "  G1 Z-975\n  G1 X152.5\n  G1 Z-1000\n  G4 P0.035\n"
            "  G1 Z-975\n  G1 X-152.5\n  G1 Z-1000\n  G4 P0.035\n"
            "o10 endrepeat\n"
            + ("G0 X0 Y0 Z-900\n" if park else "")
            + "M2\n")
