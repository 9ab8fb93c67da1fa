import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "liquid", *sys.argv[1:]]))
