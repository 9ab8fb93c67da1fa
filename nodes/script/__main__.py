import sys

from liquidlab.tools.cli import main

sys.exit(main(["run", "script", *sys.argv[1:]]))
