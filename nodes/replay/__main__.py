import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("replay", sys.argv[1:]))
