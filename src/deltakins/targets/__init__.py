"""Where the motion goes: the targets a run drives through the HAL.

* :mod:`.virtual`: the virtual robot (``loadusr -Wn vrobot python3 -m
  deltakins.targets.virtual.vrobot``): the robot's parts over time from the sampler's
  rows, recorded or shown with rerun;
* :mod:`.stepper`: the stepper chain on a PC parallel port: ``hal_parport`` emulated
  (:mod:`.stepper.parport`), the stepper drivers behind it (``loadrt stepdriver``,
  :mod:`.stepper.stepdriver`), and the run's view of the chain from outside (pins per
  joint, step-rate ceilings, the VCD; :mod:`.stepper.stepdir`).

The HAL components among them register with the HAL's loader
(:mod:`deltakins.hal.components`); their C is in csrc/hal/components/."""
