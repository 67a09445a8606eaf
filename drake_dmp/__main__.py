"""``python -m drake_dmp``: the ``drake-dmp`` command (:mod:`drake_dmp.cli`)."""

from drake_dmp.cli import console_main

if __name__ == "__main__":
    console_main()
