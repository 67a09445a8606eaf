"""``drake-dmp reproduce``, as a script: ``python scenarios/reproduce_paper.py --help`` lists the options
(:mod:`drake_dmp.cli.reproduce` holds the command)."""

from drake_dmp.cli.reproduce import main

if __name__ == "__main__":
    main()
