"""Motion planning: canonical commands to segments in machine coordinates
(:mod:`.segments`), then to a timed trajectory (next)."""
from .segments import Arc, Dwell, Line, Output, PathMode, SegmentReader, Source, Stop, Wait, segments

__all__ = ["Arc", "Dwell", "Line", "Output", "PathMode", "SegmentReader", "Source", "Stop",
           "Wait", "segments"]
