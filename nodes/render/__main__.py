import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "render", *sys.argv[1:]]))
