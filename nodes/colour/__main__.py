import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("colour", sys.argv[1:]))
