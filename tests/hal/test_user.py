"""loadusr: Python user components written for LinuxCNC's hal module, run unchanged in
simulated time."""
import textwrap
from pathlib import Path

import pytest
from support.halrun import halrun, table

from deltakins.hal import Halcmd, HalFileError

HERE = Path(__file__).parent


def run(path, out=None):
    lines = []
    cmd = Halcmd(out=lines.append if out is None else out)
    try:
        cmd.run_file(str(path))
    finally:
        cmd.hal.close()
    return cmd.hal, "\n".join(lines)


def script(tmp_path, name, body):
    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(body))
    return path


def test_a_user_component_sleeps_in_simulated_time():
    hal, out = run(HERE / "user_component.hal")
    assert hal.getp("doubler.out") == 3 * 1.75
    # one pass at load, then one each 10 ms of the 0.5 s slept: exact, as no wall
    # clock is involved
    assert hal.getp("doubler.passes") == 51
    assert not any(u.alive for u in hal.users)  # closed at the end of the file


def test_the_script_sees_the_hal_only_when_it_wakes(tmp_path):
    hal_file = tmp_path / "late.hal"
    hal_file.write_text(f"loadusr -W {HERE / 'doubler.py'}\nsetp doubler.in 2\n")
    cmd = Halcmd(out=lambda s: None)
    cmd.run_file(str(hal_file))
    hal = cmd.hal
    assert hal.getp("doubler.out") == 0.0       # it looked at t = 0, before the setp
    hal.advance(0.0099)
    assert hal.getp("doubler.out") == 0.0       # still asleep
    hal.advance(0.0001)
    assert hal.getp("doubler.out") == 4.0       # woke at 10 ms
    hal.close()
    assert not hal.users[0].alive


@pytest.mark.linuxcnc("halrun")
def test_the_same_script_under_halrun():
    theirs = halrun("user_component.hal", cwd=HERE)
    assert theirs.returncode == 0, theirs.stderr
    _, ours = run(HERE / "user_component.hal")
    mine, lcnc = table(ours), table(theirs.stdout)
    # the passes count the wall clock's sleeps there: not comparable
    for t in (mine, lcnc):
        del t["doubler.passes"]
    assert mine == lcnc and "doubler.out" in mine


def test_each_hal_gets_its_own_component():
    # `import hal` in the script is the HAL that loaded it, not a shared default
    a, _ = run(HERE / "user_component.hal")
    b, _ = run(HERE / "user_component.hal")
    assert a.components["doubler"] is not b.components["doubler"]


def test_a_failing_script_is_named_with_its_line(tmp_path):
    bad = script(tmp_path, "broken", """\
        import hal, time
        h = hal.component("broken")
        h.ready()
        time.sleep(0.01)
        raise RuntimeError("sensor unplugged")
    """)
    hal_file = tmp_path / "x.hal"
    hal_file.write_text(f"loadusr -W {bad}\nloadusr -w sleep 0.1\n")
    with pytest.raises(HalFileError) as e:
        run(hal_file)
    # the line that loaded it (not the sleep's, during which it failed), the script's
    # own line, and when
    assert e.value.line == 1 and str(e.value) == (
        f"{hal_file}:1: user component 'broken' ({bad}): RuntimeError: sensor unplugged "
        f"(at {bad}:5), at t = 0.010 s")


def test_waiting_for_a_component_that_never_becomes_ready(tmp_path):
    lazy = script(tmp_path, "lazy", """\
        import hal
        h = hal.component("lazy")
    """)
    hal_file = tmp_path / "x.hal"
    hal_file.write_text(f"loadusr -W {lazy}\n")
    with pytest.raises(HalFileError, match="waiting for component 'lazy' failed"):
        run(hal_file)
    hal_file.write_text(f"loadusr -Wn other {lazy}\n")
    with pytest.raises(HalFileError, match="waiting for component 'other' failed"):
        run(hal_file)


def test_unknown_programs_and_options(tmp_path):
    hal_file = tmp_path / "x.hal"
    for line, message in (("loadusr nosuchprogram", "no user component 'nosuchprogram'"),
                          ("loadusr -Q x.py", "unknown option '-Q'"),
                          ("unloadusr nobody", "no user component 'nobody'")):
        hal_file.write_text(line + "\n")
        with pytest.raises(HalFileError, match=message):
            run(hal_file)


def test_linuxcncs_gui_programs_are_their_pins_or_skipped_with_a_note(tmp_path):
    """rotarydelta (the vismach model) and hal_manualtoolchange: their components and
    pins, as LinuxCNC's; halui and another machine's vismach model: skipped, one note
    each; none of them an error."""
    from deltakins.hal import Hal, Halcmd

    hal_file = tmp_path / "gui.hal"
    hal_file.write_text("loadusr -W rotarydelta\nloadusr -W hal_manualtoolchange\n"
                        "loadusr halui\nloadusr -W pumagui\n"
                        "net c hal_manualtoolchange.changed\nnet g rotarydelta.pfr\n")
    hal = Hal()
    Halcmd(hal, out=lambda s: None).run_file(str(hal_file))
    pins = {name: (p.type, p.dir) for name, p in hal.pins.items()}
    assert pins == {**{f"rotarydelta.{n}": ("float", "in") for n in
                       ("joint0", "joint1", "joint2", "pfr", "tl", "sl", "fr")},
                    "hal_manualtoolchange.number": ("s32", "in"),
                    "hal_manualtoolchange.change": ("bit", "in"),
                    "hal_manualtoolchange.change_button": ("bit", "in"),
                    "hal_manualtoolchange.changed": ("bit", "out")}
    assert len(hal.notes) == 2
    assert hal.notes[0].startswith("loadusr halui: skipped")
    assert hal.notes[1].startswith("loadusr pumagui: skipped")
    hal.close()


def test_unloadusr_stops_a_script_and_wait_runs_one_to_its_end(tmp_path):
    counter = script(tmp_path, "counter", """\
        import hal, time
        h = hal.component("counter")
        h.newpin("n", hal.HAL_S32, hal.HAL_OUT)
        h.ready()
        for _ in range(5):
            h["n"] += 1
            time.sleep(0.1)
    """)
    hal_file = tmp_path / "x.hal"
    hal_file.write_text(f"loadusr -w {counter}\ngetp counter.n\n")
    hal, out = run(hal_file)
    assert out.strip() == "5" and abs(hal.time_ns - 500_000_000) == 0
    forever = tmp_path / "y.hal"
    forever.write_text(f"loadusr -W {HERE / 'doubler.py'}\nunloadusr doubler\nloadusr -w sleep 1\n")
    hal, _ = run(forever)
    assert hal.getp("doubler.passes") == 1  # stopped before it woke again


def test_real_sleep_elsewhere_is_untouched():
    import time
    run(HERE / "user_component.hal")
    t0 = time.perf_counter()
    time.sleep(0.02)
    assert time.perf_counter() - t0 >= 0.019
