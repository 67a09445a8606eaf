"""Check an installed (non-editable) drake_dmp against the checkout it was built from.

Run with the Python of a fresh venv into which only the wheel was installed, from a folder
outside the checkout:

    python .ci/check_installed.py --checkout /path/to/checkout

It fails (exit 1, every problem listed) when a module of the checkout's ``drake_dmp/`` does
not import from the installed package, when a model, config or data file of the checkout is
missing from it, or when an experiment's shipped default config does not load.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path


def source_modules(package_dir: Path) -> list[str]:
    """Every module and package of the source tree ``package_dir`` (``drake_dmp/``), by name."""
    names = []
    for path in sorted(package_dir.rglob("*.py")):
        parts = path.relative_to(package_dir.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names.append(".".join(parts))
    return names


def source_data_files(checkout: Path) -> dict[str, Path]:
    """The data files the package must ship: models/ (as drake_dmp.models), configs and data."""
    files = {}
    for path in sorted((checkout / "models").rglob("*")):
        if path.is_file() and path.suffix in (".urdf", ".sdf", ".xml"):
            files[f"models/{path.relative_to(checkout / 'models').as_posix()}"] = path
    for sub, pattern in (("configs", "*.yaml"), ("data", "*.npz"), ("scenes", "*.yaml")):
        for path in sorted((checkout / "drake_dmp" / sub).glob(pattern)):
            files[f"drake_dmp/{sub}/{path.name}"] = path
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkout", type=Path, required=True, help="the source tree the wheel was built from")
    args = parser.parse_args(argv)
    checkout = args.checkout.resolve()
    if Path.cwd().resolve().is_relative_to(checkout):
        parser.error(f"run it from a folder outside the checkout (the working directory is {Path.cwd()})")
    problems: list[str] = []

    modules = source_modules(checkout / "drake_dmp")
    for name in modules:
        try:
            module = importlib.import_module(name)
        except Exception as error:  # noqa: BLE001 -- every failure is reported, not only the first
            problems.append(f"import {name}: {type(error).__name__}: {error}")
            continue
        origin = Path(getattr(module, "__file__", "") or "").resolve()
        if origin.is_relative_to(checkout):
            problems.append(f"{name} was imported from the checkout ({origin}), not from the installed package")
    print(f"imported {len(modules) - sum(p.startswith('import ') for p in problems)} of {len(modules)} modules")

    import drake_dmp
    from drake_dmp import resources

    installed = Path(drake_dmp.__file__).resolve().parent
    roots = {"models": resources.models_dir(), "drake_dmp": installed}
    data = source_data_files(checkout)
    for key, source in data.items():
        top, rest = key.split("/", 1)
        target = roots[top] / rest
        if not target.is_file():
            problems.append(f"{key} is not in the installed package (looked at {target})")
        elif target.read_bytes() != source.read_bytes():
            problems.append(f"{key} differs between the checkout and the installed package")
    print(f"checked {len(data)} model, config and data files")

    loaded = 0
    for name in resources.CONFIG_NAMES:
        for full in (False, True):
            try:
                importlib.import_module(f"drake_dmp.experiments.{name}").load_config(full=full)
                loaded += 1
            except Exception as error:  # noqa: BLE001
                problems.append(f"drake_dmp.experiments.{name}.load_config(full={full}): "
                                f"{type(error).__name__}: {error}")
    print(f"loaded {loaded} of {2 * len(resources.CONFIG_NAMES)} default configs (quick and full of each experiment)")

    for problem in problems:
        print("FAIL:", problem, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
