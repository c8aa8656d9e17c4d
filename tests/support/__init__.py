"""What the tests share: the independent reference model (reference.py), the robots
they use (robots.py), LinuxCNC as the peer (linuxcnc.py: what is installed, and the
``linuxcnc`` marker; halrun.py, rs274.py, lcnc_session.py: running its parts), a user's
command line bounded in time and memory (hostile.py), and the HAL's kept names
(pins.py)."""
from pathlib import Path

#: the project's checkout
ROOT = Path(__file__).resolve().parents[2]
#: tests/, where the data folders are (gcode/good, gcode/bad, hal/)
TESTS = ROOT / "tests"
