import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "colour", *sys.argv[1:]]))
