import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "record", *sys.argv[1:]]))
