import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("mouse", sys.argv[1:]))
