import sys

from liquidlab.nodes.runtime.run import main

sys.exit(main("script", sys.argv[1:]))
