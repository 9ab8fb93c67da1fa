import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("liquid", sys.argv[1:]))
