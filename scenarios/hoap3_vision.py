"""``drake-dmp hoap3-vision``, as a script: ``python scenarios/hoap3_vision.py --help`` lists the options
(:mod:`drake_dmp.cli.hoap3_vision` holds the command)."""

from drake_dmp.cli.hoap3_vision import main

if __name__ == "__main__":
    main()
