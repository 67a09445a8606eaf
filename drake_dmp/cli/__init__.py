"""The ``drake-dmp`` command (also ``python -m drake_dmp``): one subcommand per scenario.

    drake-dmp reproduce [--full] [--sections 3.1,3.3] ...   the paper's experiments and the report
    drake-dmp own-robot [--arm my_arm.urdf ...]             the whole loop on your own arm
    drake-dmp iiwa-switching [--full] [--runs N] ...        Sec. 3.3: the push campaign on the grasp station
    drake-dmp hoap3-vision [--behaviours static,camera]     Sec. 3.2: the HOAP-3 behaviours one by one
    drake-dmp iiwa-controller --lcm-url URL --model DIR     the Sec. 3.3 controller over Drake's iiwa LCM
    drake-dmp config NAME                                   print a shipped experiment config (YAML)

``drake-dmp SUBCOMMAND --help`` gives each one's options; ``scenarios/*.py`` run the same
functions. Each subcommand module has ``build_parser(prog)`` and ``main(argv, prog=...)``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from drake_dmp import resources

__all__ = ["COMMANDS", "main"]

#: subcommand -> (module under drake_dmp.cli, one-line summary)
COMMANDS = {
    "reproduce": ("reproduce", "run the paper's experiments and write the report (quick size by default)"),
    "own-robot": ("own_robot", "the generalized movement on your own arm (URDF/SDF + a database of demonstrations)"),
    "iiwa-switching": ("iiwa_switching", "Sec. 3.3: switching primitives under pushes on the iiwa grasp station"),
    "hoap3-vision": ("hoap3_vision", "Sec. 3.2: vision-guided reaching with the HOAP-3, behaviour by behaviour"),
    "iiwa-controller": ("iiwa_controller", "the Sec. 3.3 controller (or the simulated station) over Drake's iiwa LCM"),
    "config": (None, "print a shipped experiment config: " + ", ".join(resources.CONFIG_NAMES)),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drake-dmp", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Real-time generalization of demonstrated movements (Forte, Gams, Morimoto, Ude 2012) in Drake.",
        epilog="subcommands:\n" + "\n".join(f"  {name:<16} {summary}" for name, (_, summary) in COMMANDS.items())
        + "\n\n'drake-dmp SUBCOMMAND --help' lists the options of each.")
    parser.add_argument("command", choices=list(COMMANDS), metavar="SUBCOMMAND", help="one of the subcommands below")
    parser.add_argument("args", nargs=argparse.REMAINDER, help="the subcommand's options")
    return parser


def _config(argv, prog: str) -> str:
    parser = argparse.ArgumentParser(prog=prog, description="Prints a shipped experiment config (YAML with "
                                     "'quick' and 'full' entries); copy it, edit it, pass it with --config.")
    parser.add_argument("name", choices=resources.CONFIG_NAMES)
    args = parser.parse_args(argv)
    text = resources.config_text(args.name)
    sys.stdout.write(text)
    return text


def main(argv=None):
    """Runs ``drake-dmp SUBCOMMAND ...``; returns what the subcommand's ``main`` returned."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = _parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        if not argv:
            parser.exit(2)
        parser.exit(0)
    args = parser.parse_args(argv[:1])
    prog = f"drake-dmp {args.command}"
    module_name, _ = COMMANDS[args.command]
    if module_name is None:
        return _config(argv[1:], prog)
    module = importlib.import_module(f"drake_dmp.cli.{module_name}")
    return module.main(argv[1:], prog=prog)


def console_main() -> None:
    """The console-script entry point: exit status 0 on success (argparse exits 2 on a usage error)."""
    main()
    sys.exit(0)
