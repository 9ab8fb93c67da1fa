import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("record", sys.argv[1:]))
