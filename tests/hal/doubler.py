#!/usr/bin/env python3
"""A LinuxCNC user component: out = gain * in, and how many times it looked."""
import sys
import time

import hal

h = hal.component("doubler")
h.newpin("in", hal.HAL_FLOAT, hal.HAL_IN)
h.newpin("out", hal.HAL_FLOAT, hal.HAL_OUT)
h.newpin("passes", hal.HAL_S32, hal.HAL_OUT)
h.newpin("gain", hal.HAL_FLOAT, hal.HAL_IN)
h["gain"] = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
h.ready()
try:
    while True:
        h["out"] = h["in"] * h["gain"]
        h["passes"] = h["passes"] + 1
        time.sleep(0.01)
except KeyboardInterrupt:
    raise SystemExit from None
