import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("tracker", sys.argv[1:]))
