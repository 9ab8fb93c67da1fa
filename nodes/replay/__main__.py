import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "replay", *sys.argv[1:]]))
