import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "tracker", *sys.argv[1:]]))
