"""``drake-dmp iiwa-controller``, as a script: ``python scenarios/iiwa_controller.py --help`` lists the options
(:mod:`drake_dmp.cli.iiwa_controller` holds the command)."""

from drake_dmp.cli.iiwa_controller import main

if __name__ == "__main__":
    main()
