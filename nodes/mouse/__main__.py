import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "mouse", *sys.argv[1:]]))
