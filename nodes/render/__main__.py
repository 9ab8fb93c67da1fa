import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("render", sys.argv[1:]))
