"""The stepper chain on a PC parallel port: the emulated port (:mod:`.parport`), the
drivers behind it (:mod:`.stepdriver`) and a run's view of the chain (:mod:`.stepdir`)."""
