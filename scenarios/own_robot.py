"""``drake-dmp own-robot``, as a script: ``python scenarios/own_robot.py --help`` lists the options
(:mod:`drake_dmp.cli.own_robot` holds the command)."""

from drake_dmp.cli.own_robot import main

if __name__ == "__main__":
    main()
