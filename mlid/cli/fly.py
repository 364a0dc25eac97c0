"""``mlid fly``: a person flies the task (a live compensatory display and a stick).

``mlid fly --protocol P.toml --subject ID --out DIR`` flies every condition of the protocol
``trials`` times (``--condition NAME`` for one condition, ``--trials N`` to override) with the
joystick or gamepad (``--input joystick``, the default; ``--device``, ``--axis``,
``--invert``, ``--gain``), the mouse or the keyboard, after a calibration screen; the trials
land in ``DIR/ID/<condition>/`` (:mod:`mlid.fly.session`). ``mlid fly --review DIR``
identifies a session's trials and draws them against the pilot model (:mod:`mlid.fly.review`).
``--headless`` uses SDL's dummy video driver, the fast clock and the pilot model (Table 1,
no motion) as a scripted stick: a demonstration that writes a session in seconds.
"""

from __future__ import annotations

import argparse

from mlid.cli.common import finite_float, in_path, nonneg_int, positive_int

__all__ = ["add_fly_arguments", "run_fly"]


def add_fly_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid fly``."""
    p.add_argument("--protocol", help="the experiment protocol (.toml), e.g. protocols/sec6.toml")
    p.add_argument("--subject", help="the person's identifier (file names)")
    p.add_argument("--out", help="session folder (trial files)")
    p.add_argument("--condition", default=None, help="fly this condition only")
    p.add_argument("--trials", type=positive_int, default=None, help="trials per condition")
    p.add_argument(
        "--input",
        default="joystick",
        help="joystick (default), mouse or keyboard (left/right arrows)",
    )
    p.add_argument("--device", type=nonneg_int, default=0, help="joystick number (default 0)")
    p.add_argument("--axis", type=nonneg_int, default=0, help="joystick axis (default 0)")
    p.add_argument("--invert", action="store_true", help="invert the axis")
    p.add_argument("--gain", type=finite_float, default=1.0, help="control per axis unit")
    p.add_argument(
        "--display-gain", type=finite_float, default=3.0, help="horizon roll per rad of error"
    )
    p.add_argument("--size", type=positive_int, default=600, help="window size [pixels]")
    p.add_argument("--no-calibration", action="store_true", help="skip the calibration screen")
    p.add_argument("--review", default=None, metavar="DIR", help="identify a session folder")
    p.add_argument("--recipe", default=None, help="recipe of --review (default 'default')")
    p.add_argument(
        "--headless",
        action="store_true",
        help="no window, fast clock, the pilot model as the stick (a demonstration)",
    )


def _review(args: argparse.Namespace) -> int:
    from mlid.fly.review import review_session

    for r in review_session(args.review, args.recipe):
        print(f"{r.condition}: {r.trials} trials averaged, ARX VAF {r.arx_vaf:.1f} % -> {r.figure}")
    return 0


def _scripted_pilot(display: object, mapping: object, dt: float) -> object:
    """The Table 1 pilot model without motion (``Km = 0``) as a scripted stick."""
    import dataclasses

    from agents.pilot_model import PilotModelPilot
    from identification.pilot_model import PilotModelParameters
    from mlid.fly.inputs import ScriptedDevice

    pilot = PilotModelPilot(
        dataclasses.replace(PilotModelParameters(), Km=0.0), dt=dt, obs_names=("e",)
    )
    return ScriptedDevice(
        lambda e: float(pilot.control([e])[0]) / 2.0, display=display, mapping=mapping
    )


def run_fly(args: argparse.Namespace) -> int:
    """Fly a session (or review one); returns 0.

    Raises
    ------
    CliError
        For a missing protocol, or without ``--protocol``, ``--subject`` and ``--out``.
    FlyError
        No pygame-ce, no display, no joystick (the mouse offered), an unwritable ``--out``.
    """
    from mlid.cli.common import CliError

    if args.review is not None:
        return _review(args)
    missing = [f for f in ("protocol", "subject", "out") if getattr(args, f) is None]
    if missing:
        raise CliError(f"mlid fly needs {', '.join('--' + m for m in missing)} (or --review DIR)")
    from mlid.experiment import load_protocol
    from mlid.fly import display as fly_display
    from mlid.fly.inputs import AxisMapping, calibrate, open_device
    from mlid.fly.realtime import FastClock
    from mlid.fly.session import check_out_dir, run_session

    protocol = load_protocol(in_path(args.protocol, "PROTOCOL"))
    if args.condition is not None:
        protocol.condition(args.condition)  # refuse an unknown name before any window
    out = check_out_dir(args.out)
    if args.headless:
        fly_display.headless()
    display = fly_display.Display(size=args.size, gain=args.display_gain)
    mapping = AxisMapping(0.0, args.gain, args.invert)
    try:
        clock = None
        if args.headless:
            device = _scripted_pilot(display, mapping, protocol.task["dt"])
            keys: list[str] | None = ["space"] * 1000
            clock = FastClock()
        else:
            device = open_device(
                args.input, display, protocol.task["dt"], index=args.device, axis=args.axis,
                mapping=mapping,
            )  # fmt: skip
            keys = None
            if not args.no_calibration and args.input == "joystick":
                calibrate(display, device)
        conditions = [args.condition] if args.condition else None
        result = run_session(
            protocol, args.subject, out, device, display, conditions=conditions,
            trials=args.trials, keys=keys, clock=clock,
        )  # fmt: skip
    finally:
        display.close()
    ok = result.complete()
    print(
        f"mlid fly: {len(ok)} trial(s) complete, {len(result.trials) - len(ok)} rejected, "
        f"{len(result.skipped)} already on disk; session {result.ended_by} -> {out}"
    )
    for t in result.trials:
        print(f"  {t.condition} trial {t.trial}: {t.status} {t.reason} ({t.timing.line()})")
    return 0
