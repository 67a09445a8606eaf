"""``drake-dmp iiwa-switching``, as a script: ``python scenarios/iiwa_switching.py --help`` lists the options
(:mod:`drake_dmp.cli.iiwa_switching` holds the command)."""

from drake_dmp.cli.iiwa_switching import main

if __name__ == "__main__":
    main()
