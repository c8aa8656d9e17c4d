"""Counting the HAL's batched runs of ticks (a thread's, or all threads' at once), to show
that a run was batched or passed."""
from deltakins.hal import core


def count_batches(monkeypatch, batches):
    """Record every run of many ticks in one C call: a thread's (Thread.run_ticks, k
    its ticks) or all threads' at once (Hal._run_c_threads, k their stretch in ns)."""
    ticks, together = core.Thread.run_ticks, core.Hal._run_c_threads
    monkeypatch.setattr(core.Thread, "run_ticks",
                        lambda self, start, k: batches.append(k) or ticks(self, start, k))
    monkeypatch.setattr(core.Hal, "_run_c_threads",
                        lambda self, threads, due, end: batches.append(end - self.time_ns)
                        or together(self, threads, due, end))
